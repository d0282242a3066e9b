"""What every kernel shares: the info core, the model-aware ``SamplingAlgorithm``, and the
checks of counts.

Every kernel's info record (``PseudoMarginalInfo``, ``CAMEOInfo``, ``TemperingInfo``) begins
with the fields of ``KernelInfo``, in that order and under those names, so the drivers, the
tempering wrapper and the InferenceData conversion read one shape: ``core(info)``. The
per-point summaries of the episodes (mean return, mean length, curiosity error) are in the
``current_aux`` / ``proposal_aux`` fields where a kernel has them.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import numpy as np
from blackjax.base import SamplingAlgorithm

from ..envs.base import Array

# The model kernels by name (``Model.algorithm``, ``cameo-mcmc run --kernel``): the three
# single-temperature kernels, parallel tempering over each of them, differential evolution and
# pseudo-marginal Langevin.
TEMPERABLE = ("pm", "mcwm", "cameo")
KERNELS = ("cameo", "mcwm", "pm") + tuple(f"pt-{k}" for k in TEMPERABLE) + ("de", "langevin")
MIN_POPULATION = 4  # differential evolution: two halves of at least two chains


class KernelInfo(NamedTuple):
    """The core of every kernel's info: one MH step of one chain."""

    acceptance_rate: Array  # min(1, exp(log MH ratio)); 0 for a non-finite proposal
    is_accepted: Array
    is_nonfinite: Array  # the proposal's estimate or prior was NaN or +-inf: rejected, counted
    env_steps: Array  # int32, env steps simulated this step (0 for estimators without episodes)
    current_log_estimate: Array  # the log-estimate the MH test used for the current point
    proposal_log_estimate: Array
    current_log_prior: Array
    proposal_log_prior: Array


CORE_FIELDS = KernelInfo._fields


class EpisodeMeans(NamedTuple):
    """What a point's episodes report (CAMEO's info's ``current_aux`` / ``proposal_aux``)."""

    mean_return: Array  # undiscounted, over the episodes scored (IS estimate for a proposal
    # under "bootstrap"/"td" without fallback)
    curiosity_error: Array  # the curiosity term: mean L over the episodes scored, or the novelty bonus B
    mean_length: Array


def core(info: Any) -> KernelInfo:
    """The ``KernelInfo`` part of any of our kernels' infos (a view, no copy)."""
    return KernelInfo(*(getattr(info, f) for f in CORE_FIELDS))


def kept(info: Any, proposal: Any, current: Any) -> Any:
    """The value at the point the chain holds after the step: ``proposal`` where it was
    accepted, ``current`` elsewhere (numpy, host side, any shapes that broadcast)."""
    return np.where(np.asarray(info.is_accepted), np.asarray(proposal), np.asarray(current))


class ModelSamplingAlgorithm(SamplingAlgorithm):
    """A ``SamplingAlgorithm`` that also knows the model it samples (``mcwm``, ``cameo``, ``pt-*``).

    It is still the ``(init, step)`` NamedTuple BlackJAX users expect (unpacking, indexing,
    ``blackjax`` utilities); ``model``, ``kernel_name``, ``hyperparameters`` and, for parallel
    tempering, ``replica`` are declared constructor arguments that ``_replace`` carries over.
    They let ``sample`` draw initial positions from the model's policy and the diagnostics
    record the kernel and its hyperparameters.
    """

    model: Any
    kernel_name: str
    hyperparameters: dict
    replica: Any

    _META = ("model", "kernel_name", "hyperparameters", "replica")

    def __new__(cls, init, step, model=None, kernel_name: str = "custom",
                hyperparameters: dict | None = None, replica: Any = None):
        self = super().__new__(cls, init, step)
        self.model, self.kernel_name = model, kernel_name
        self.hyperparameters, self.replica = dict(hyperparameters or {}), replica
        return self

    def _replace(self, **changes):
        meta = {k: changes.pop(k, getattr(self, k)) for k in self._META}
        base = SamplingAlgorithm(self.init, self.step)._replace(**changes)
        return ModelSamplingAlgorithm(base.init, base.step, **meta)


class PopulationAlgorithm(ModelSamplingAlgorithm):
    """A ``SamplingAlgorithm`` whose ``step(keys[chain], states[chain], axis_name=None)`` moves
    all chains at once, each chain's proposal drawing on the others (``init`` is per chain);
    ``axis_name`` is the mesh axis of the chains when they are sharded over devices."""

    population = True
    min_chains = MIN_POPULATION  # differential evolution: two halves of at least two chains
    chain_multiple = 2  # the chains on each device: a multiple of this (the halves by parity)

    def _replace(self, **changes):
        r = super()._replace(**changes)
        return type(self)(r.init, r.step, r.model, r.kernel_name, r.hyperparameters, r.replica)


class SharedStateAlgorithm(PopulationAlgorithm):
    """A population kernel whose chains move independently given a state they share (CAMEO's
    shared novelty estimator): any number of chains, on any number of devices."""

    min_chains = 1
    chain_multiple = 1


def is_population(algorithm) -> bool:
    return bool(getattr(algorithm, "population", False))


def chain_multiple(algorithm) -> int:
    """How many chains each device must hold a multiple of (1 for a per-chain kernel)."""
    return int(getattr(algorithm, "chain_multiple", 1)) if is_population(algorithm) else 1


def step_all(algorithm, keys, states, axis_name: str | None = None):
    """One step of every chain: vmapped per chain, or the population's own step."""
    if is_population(algorithm):
        return algorithm.step(keys, states, axis_name)
    return jax.vmap(algorithm.step)(keys, states)


def with_model(algorithm: SamplingAlgorithm, model, kernel_name: str, hyperparameters: dict,
               replica: Any = None) -> ModelSamplingAlgorithm:
    """``algorithm`` with its model, name and hyperparameters attached."""
    return ModelSamplingAlgorithm(algorithm.init, algorithm.step, model, kernel_name, hyperparameters, replica)


def prior_name(prior: Any) -> str:
    """How a prior is recorded: its spec string, or the repr of a distribution or callable."""
    return prior if isinstance(prior, str) else repr(prior)
