"""What ``sample`` returns."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..envs.base import Array


class Evaluation(NamedTuple):
    """Fresh evaluation episodes of each draw's policy, computed inside the scan."""

    mean_return: Array  # [chain, draw], undiscounted
    solved: Array  # [chain, draw] bool, model.solved on those episodes
    mean_length: Array  # [chain, draw]


class SampleResult(NamedTuple):
    """What ``sample`` returns (``cameo_mcmc.diagnostics.to_inference_data`` turns it into ArviZ's ``InferenceData``).

    Attributes
    ----------
    positions : Array
        ``[chain, draw, *position_shape]``.
    infos : pytree
        Each leaf ``[chain, draw, ...]``: the kernel's info (``kernels.base.KernelInfo`` first).
    final_state : pytree
        The chains' last states (leading ``[chain]``): resume from here.
    initial_positions : Array
        ``[chain, *position_shape]``.
    evaluations : Evaluation, optional
        Fresh episodes of the final policies (with ``evaluation_episodes > 0``).
    metadata : dict, optional
        Kernel, hyperparameters, sizes, phases, wall time.
    """

    positions: Array  # [chain, draw, *position_shape]
    infos: Any  # each leaf [chain, draw, ...]; the kernel's info (``kernels.base.KernelInfo`` first)
    final_state: Any  # the chains' last states (leading [chain]); resume from here
    initial_positions: Array  # [chain, *position_shape]
    evaluations: Evaluation | None = None  # with evaluation_episodes > 0
    metadata: dict | None = None  # kernel, hyperparameters, sizes, wall time


def join_draws(*parts: Any) -> Any:
    """Pytrees of ``[chain, draw, ...]`` leaves joined along the draw axis, on the host: a
    ``jnp.concatenate`` of P parts is a compiled program of its own for every P and shape
    (tens of them, seconds in all, for a run in segments)."""
    return jax.tree.map(lambda *xs: jnp.asarray(np.concatenate([np.asarray(x) for x in xs], axis=1)), *parts)
