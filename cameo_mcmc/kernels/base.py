"""What every kernel shares: the info core, the population kernels' own type, the record of a
kernel built on a model (``ModelAlgorithm``: the plain algorithm and its model, name and
hyperparameters beside it), and the checks of counts.

Every kernel's info record (``PseudoMarginalInfo``, ``CAMEOInfo``, ``TemperingInfo``) begins
with the fields of ``KernelInfo``, in that order and under those names, so the drivers, the
tempering wrapper and the InferenceData conversion read one shape: ``core(info)``. The
per-point summaries of the episodes (mean return, mean length, curiosity error) are in the
``current_aux`` / ``proposal_aux`` fields where a kernel has them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Callable, Mapping, NamedTuple

import jax
import numpy as np
from blackjax.base import SamplingAlgorithm

from .info import CORE_FIELDS, EpisodeMeans, KernelInfo, core, kept

__all__ = ["CORE_FIELDS", "EpisodeMeans", "KernelInfo", "MIN_POPULATION", "ModelAlgorithm",
           "PopulationAlgorithm", "RANDOM_WALK", "TEMPERABLE", "chain_multiple", "check_algorithm",
           "check_population_batch", "core", "is_population", "is_smc", "kept", "min_chains", "plain", "prior_name",
           "shared_state_algorithm", "step_all"]

# The kernels parallel tempering runs at every level (``pt-NAME``; the model kernels by name are
# ``kernels.specs.SPECS``'s keys, ``KERNELS`` there).
RANDOM_WALK = ("pm", "mcwm")  # the chains whose random-walk scale warmup adapts
TEMPERABLE = RANDOM_WALK + ("cameo",)
MIN_POPULATION = 4  # differential evolution: two halves of at least two chains


class PopulationAlgorithm(NamedTuple):
    """A kernel that moves all chains at once: its own type, not a ``SamplingAlgorithm``, so
    nothing steps it one chain at a time.

    Attributes
    ----------
    init : callable
        ``init(position, rng_key)``, per chain.
    step : callable
        ``step(keys[chain], states[chain], axis_name=None)``, each chain's move drawing on the
        others; ``axis_name`` is the mesh axis of the chains when they are sharded over devices.
    min_chains : int
        The fewest chains it runs (differential evolution: two halves of at least two).
    chain_multiple : int
        The chains on each device: a multiple of this (DE's halves by parity).
    """

    init: Callable
    step: Callable
    min_chains: int = MIN_POPULATION
    chain_multiple: int = 2


def shared_state_algorithm(init: Callable, step: Callable) -> PopulationAlgorithm:
    """A population kernel whose chains move independently given a state they share.

    Parameters
    ----------
    init, step : callable
        As ``PopulationAlgorithm``'s (CAMEO's shared novelty estimator).

    Returns
    -------
    PopulationAlgorithm
        Any number of chains, on any number of devices.
    """
    return PopulationAlgorithm(init, step, min_chains=1, chain_multiple=1)


Algorithm = SamplingAlgorithm | PopulationAlgorithm


def check_population_batch(keys: Any, states: Any, kernel: str) -> None:
    """Refuse a population step given one chain's state, or keys for another number of chains.

    Parameters
    ----------
    keys : Array
        The step's keys, [chain].
    states : pytree
        The chains' states (their ``position`` [chain, D]).
    kernel : str
        The kernel's name, for the message.

    Returns
    -------
    None
        Raises ``ValueError`` in one line naming the call that works, not an index error from
        inside the kernel.
    """
    position = getattr(states, "position", None)
    if position is None:
        return
    if np.ndim(position) < 2:
        raise ValueError(f"{kernel} is a population kernel: step(keys[chain], states[chain]) takes every chain's "
                         f"state stacked (states = jax.vmap(algo.init)(positions [chain, D], keys [chain])); "
                         f"got one chain's (position shape {tuple(np.shape(position))}): use cm.sample, or stack")
    n = np.shape(position)[0]
    k = np.shape(keys)[0] if np.ndim(keys) else None
    if k != n:
        raise ValueError(f"{kernel} step: keys must be one per chain, [chain] = [{n}], got shape {tuple(np.shape(keys))}")


@dataclass(frozen=True, eq=False)
class ModelAlgorithm:
    """A kernel built on a model (``cm.mcwm``, ``cm.cameo``, ``model.algorithm(...)``).

    ``init`` / ``step`` and unpacking (``init, step = algo``) are the algorithm's.

    Attributes
    ----------
    algorithm : SamplingAlgorithm or PopulationAlgorithm
        The plain kernel.
    model : Model
        Initial positions and scoring, for ``sample`` and the diagnostics.
    kernel_name : str
        The registry's name.
    hyperparameters : Mapping
        As used, read-only.
    replica : Replica
        Parallel tempering's level kernel (None otherwise).
    """

    algorithm: Algorithm
    model: Any = None
    kernel_name: str = "custom"
    hyperparameters: Mapping[str, Any] = field(default_factory=dict)
    replica: Any = None

    def __post_init__(self):
        if not isinstance(self.algorithm, (SamplingAlgorithm, PopulationAlgorithm)) and not is_smc(self.algorithm):
            raise ValueError(f"algorithm must be a SamplingAlgorithm, a PopulationAlgorithm or an SMCAlgorithm, got "
                             f"{type(self.algorithm).__name__}")
        object.__setattr__(self, "hyperparameters", MappingProxyType(dict(self.hyperparameters)))

    @property
    def init(self) -> Callable:
        return self.algorithm.init

    @property
    def step(self) -> Callable:
        return self.algorithm.step

    def __iter__(self):
        return iter((self.algorithm.init, self.algorithm.step))

    def replace(self, **changes: Any) -> "ModelAlgorithm":
        """The same record with some fields changed (e.g. ``algorithm=`` a wrapped step)."""
        return dataclasses.replace(self, **changes)


def is_smc(algorithm: Any) -> bool:
    """Whether a kernel is a tempered SMC sampler (``kernels.smc_model.SMCAlgorithm``: run by
    ``sample_smc``, level by level, not stepped per chain by ``sample``).

    Parameters
    ----------
    algorithm : ModelAlgorithm or any

    Returns
    -------
    bool
    """
    return bool(getattr(plain(algorithm), "anneals", False))


def plain(algorithm: Any) -> Any:
    """The bare algorithm of a ``ModelAlgorithm``.

    Parameters
    ----------
    algorithm : ModelAlgorithm or any
        A record, or anything else (returned as it is).

    Returns
    -------
    SamplingAlgorithm or PopulationAlgorithm or any
    """
    return algorithm.algorithm if isinstance(algorithm, ModelAlgorithm) else algorithm


def is_population(algorithm: Any) -> bool:
    """Whether a kernel's step moves all chains at once.

    Parameters
    ----------
    algorithm : ModelAlgorithm, SamplingAlgorithm or PopulationAlgorithm

    Returns
    -------
    bool
    """
    return isinstance(plain(algorithm), PopulationAlgorithm)


def min_chains(algorithm: Any) -> int:
    """The fewest chains the kernel runs.

    Parameters
    ----------
    algorithm : ModelAlgorithm, SamplingAlgorithm or PopulationAlgorithm

    Returns
    -------
    int
        1 for a per-chain kernel.
    """
    return int(plain(algorithm).min_chains) if is_population(algorithm) else 1


def chain_multiple(algorithm: Any) -> int:
    """How many chains each device must hold a multiple of.

    Parameters
    ----------
    algorithm : ModelAlgorithm, SamplingAlgorithm or PopulationAlgorithm

    Returns
    -------
    int
        1 for a per-chain kernel.
    """
    return int(plain(algorithm).chain_multiple) if is_population(algorithm) else 1


def check_algorithm(algorithm: Any, population: bool = True) -> None:
    """Refuse what is not a kernel, in one line.

    Parameters
    ----------
    algorithm : any
        Accepted: a ``SamplingAlgorithm``, a ``PopulationAlgorithm`` (where ``population``) or a
        ``ModelAlgorithm`` of one.
    population : bool
        Whether a population kernel is accepted.

    Returns
    -------
    None
        Raises ``ValueError`` otherwise.
    """
    if is_smc(algorithm):
        raise ValueError("this is a tempered SMC kernel (kernel 'smc'): its populations anneal level by level; "
                         "run it with cameo_mcmc.sample_smc(algo, key, num_populations=4)")
    if not population and is_population(algorithm):
        raise ValueError(f"{getattr(algorithm, 'kernel_name', 'this')} is a population kernel (its step moves all "
                         f"chains at once): it cannot be stepped one chain at a time; run it with cameo_mcmc.sample")
    if not isinstance(plain(algorithm), (SamplingAlgorithm, PopulationAlgorithm)):
        raise ValueError(f"algorithm must be a blackjax SamplingAlgorithm, a PopulationAlgorithm or a "
                         f"ModelAlgorithm of one, got {type(algorithm).__name__}")


def step_all(algorithm, keys, states, axis_name: str | None = None):
    """One step of every chain: vmapped per chain, or the population's own step.

    Parameters
    ----------
    algorithm : ModelAlgorithm, SamplingAlgorithm or PopulationAlgorithm
    keys : Array
        [chain] keys.
    states : pytree
        The chains' states, leading [chain] axis.
    axis_name : str, optional
        The chains' mesh axis under ``shard_map`` (population kernels).

    Returns
    -------
    tuple
        ``(states, infos)``, leading [chain] axis.
    """
    if is_population(algorithm):
        return algorithm.step(keys, states, axis_name)
    return jax.vmap(algorithm.step)(keys, states)


def prior_name(prior: Any) -> str:
    """How a prior is recorded.

    Parameters
    ----------
    prior : str, distribution or callable

    Returns
    -------
    str
        Its spec string, or the repr of a distribution or callable.
    """
    return prior if isinstance(prior, str) else repr(prior)
