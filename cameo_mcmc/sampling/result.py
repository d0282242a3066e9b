"""What ``sample`` returns."""

from __future__ import annotations

from typing import Any, NamedTuple

from ..envs.base import Array


class Evaluation(NamedTuple):
    """Fresh evaluation episodes of each draw's policy, computed inside the scan."""

    mean_return: Array  # [chain, draw], undiscounted
    solved: Array  # [chain, draw] bool, model.solved on those episodes
    mean_length: Array  # [chain, draw]


class SampleResult(NamedTuple):
    positions: Array  # [chain, draw, *position_shape]
    infos: Any  # each leaf [chain, draw, ...]; the kernel's info (``kernels.base.KernelInfo`` first)
    final_state: Any  # the chains' last states (leading [chain]); resume from here
    initial_positions: Array  # [chain, *position_shape]
    evaluations: Evaluation | None = None  # with evaluation_episodes > 0
    metadata: dict | None = None  # kernel, hyperparameters, sizes, wall time
