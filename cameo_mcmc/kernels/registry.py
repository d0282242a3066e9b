"""The model kernels by name: what ``Model.algorithm`` and the CLI's choices read
(``KERNELS``, ``EVALUATIONS``), each built from its spec (``kernels.specs``)."""

from __future__ import annotations

from typing import Any

from .base import KERNELS, TEMPERABLE, ModelAlgorithm
from .cameo import EVALUATIONS
from .specs import SPECS, get

__all__ = ["EVALUATIONS", "KERNELS", "SPECS", "TEMPERABLE", "build"]


def build(model, kernel: str, **hyper: Any) -> ModelAlgorithm:
    """The ``SamplingAlgorithm`` of a kernel on a model (``specs.SPECS[kernel].build``).

    Parameters
    ----------
    model : Model
        Its ``defaults`` fill what is not given.
    kernel : str
        ``"cameo"`` (the model's CAMEO), ``"cameo-paper"`` (Algorithm 2), ``"cameo-novelty"``
        (the shared novelty, annealed), ``"mcwm"`` (Algorithm 1), ``"pm"`` (exact
        pseudo-marginal), parallel tempering ``"pt-pm"``, ``"pt-mcwm"``, ``"pt-cameo"``,
        ``"de"`` (differential evolution moves) or ``"langevin"``; an unknown name is one line
        naming the choices.
    **hyper
        The kernel's hyperparameters (its spec's); another kernel's is a one-line error
        naming its owner.

    Returns
    -------
    ModelAlgorithm
    """
    return get(kernel).build(model, **hyper)
