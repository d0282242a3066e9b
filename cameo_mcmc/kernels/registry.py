"""The model kernels by name: one registry that ``Model.algorithm`` and the CLI's choices
read (``KERNELS``, ``EVALUATIONS``)."""

from __future__ import annotations

from typing import Any

from .base import KERNELS, TEMPERABLE, ModelAlgorithm
from .cameo import EVALUATIONS, cameo
from .differential_evolution import differential_evolution
from .langevin import langevin
from .mcwm import mcwm
from .parallel_tempering import tempered

__all__ = ["EVALUATIONS", "KERNELS", "TEMPERABLE", "build"]


def build(model, kernel: str, **hyper: Any) -> ModelAlgorithm:
    """The ``SamplingAlgorithm`` of ``kernel`` on ``model``: ``"cameo"`` (Algorithm 2),
    ``"mcwm"`` (Algorithm 1), ``"pm"`` (exact pseudo-marginal), or parallel tempering over
    one of them, ``"pt-pm"``, ``"pt-mcwm"``, ``"pt-cameo"`` (``tempering.tempered``), ``"de"``
    (exact pseudo-marginal chains with differential-evolution population moves) or
    ``"langevin"`` (exact pseudo-marginal chains proposing along the episodes' gradient)."""
    if kernel == "cameo":
        return cameo(model, **hyper)
    if kernel in ("mcwm", "pm"):
        return mcwm(model, refresh_current=kernel == "mcwm", **hyper)
    if kernel == "de":
        return differential_evolution(model, **hyper)
    if kernel == "langevin":
        return langevin(model, **hyper)
    if kernel in KERNELS:
        return tempered(model, kernel[3:], **hyper)
    raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
