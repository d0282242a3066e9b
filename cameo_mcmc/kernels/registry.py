"""The model kernels by name: what ``Model.algorithm`` and the CLI's choices read
(``KERNELS``, ``EVALUATIONS``), each built from its spec (``kernels.specs``)."""

from __future__ import annotations

from typing import Any

from .base import KERNELS, TEMPERABLE, ModelAlgorithm
from .cameo import EVALUATIONS
from .specs import SPECS, get

__all__ = ["EVALUATIONS", "KERNELS", "SPECS", "TEMPERABLE", "build"]


def build(model, kernel: str, **hyper: Any) -> ModelAlgorithm:
    """The ``SamplingAlgorithm`` of ``kernel`` on ``model`` (``specs.SPECS[kernel].build``):
    ``"cameo"`` (the model's CAMEO), ``"cameo-paper"`` (Algorithm 2), ``"cameo-novelty"`` (the
    shared novelty, annealed), ``"mcwm"`` (Algorithm 1), ``"pm"`` (exact pseudo-marginal),
    parallel tempering ``"pt-pm"``, ``"pt-mcwm"``, ``"pt-cameo"``, ``"de"`` (differential
    evolution moves) or ``"langevin"``. An unknown name is one line naming the choices."""
    return get(kernel).build(model, **hyper)
