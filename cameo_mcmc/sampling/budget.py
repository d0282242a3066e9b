"""Sampling to an env-step budget: the comparisons between kernels are made at equal cost."""

from __future__ import annotations

import sys

import jax
import numpy as np
from blackjax.base import SamplingAlgorithm

from ..envs.base import Array
from ..kernels import specs
from ..kernels.base import core
from ..kernels.hyperparameters import count
from ..keys import as_key
from . import phases
from .driver import initial_states, sample
from .result import SampleResult, join_draws


def sample_budget(
    algorithm: SamplingAlgorithm,
    rng_key: Array,
    *,
    num_chains: int,
    budget: int,
    segment: int = 25,
    max_steps: int | None = None,
    progress: bool = False,
    initial_state=None,
    engine: str | None = None,
) -> SampleResult:
    """Run ``num_chains`` chains until they have simulated ``budget`` env steps in all.

    Kernels differ in env steps per MH step (MCwM 2N episodes, exact PM N; lengths change),
    so comparisons are made at one env-step budget. The chains run in compiled segments of ``segment`` steps (one ``sample`` call
    each, the compiled program reused), continued from the previous segment's state; the
    budget is checked between segments, so it is overshot by less than one segment.
    ``max_steps`` caps the MH steps (a kernel stuck on one-step episodes would otherwise
    take a hundred thousand steps): then the budget may be left unspent, and
    ``metadata["env_steps"]`` says how much was spent.
    A fresh run of a kernel with an exploration phase gives it the model's share of the
    budget and the exact chain the rest (``sampling.phases.explore_in_budget``;
    ``metadata["phases"]``).

    Parameters
    ----------
    algorithm : SamplingAlgorithm, PopulationAlgorithm or ModelAlgorithm
        The kernel.
    rng_key : jax.Array
        Segment i uses ``fold_in(rng_key, i)``.
    num_chains, budget : int
        Chains, and the env steps they simulate in all.
    segment : int
        MH steps per compiled segment (the budget is checked between segments).
    max_steps : int, optional
        A cap on the MH steps. (``initial_state``: chains to continue, e.g. a warmup's, instead
        of new ones; ``engine``: as ``sample``'s.)
    progress : bool
        The env steps spent, on stderr (a line kept up to date, or one a tenth of the budget).

    Returns
    -------
    SampleResult
        As ``sample``'s, with ``metadata["env_steps"]`` and ``["env_step_budget"]``.
    """
    rng_key = as_key(rng_key)
    algorithm = specs.with_engine(algorithm, engine)
    count("budget", budget)
    segment = count("segment", segment)
    cap = None if max_steps is None else count("max_steps", max_steps)
    if initial_state is None and cap is None:  # an exploration phase: the model's share of the budget
        run = lambda algo, key, budget, initial_state: sample_budget(  # noqa: E731
            algo, key, num_chains=num_chains, budget=budget, segment=segment, progress=progress,
            initial_state=initial_state if initial_state is not None else
            initial_states(algo, jax.random.fold_in(key, 0), num_chains=num_chains))
        two = phases.explore_in_budget(algorithm, rng_key, num_chains=num_chains, budget=budget, segment=segment,
                                       progress=progress, run_budget=run)
        if two is not None:
            return _joined(*two, budget, algorithm.hyperparameters)
    state = initial_state
    if state is None:  # initialised apart, so that every segment runs one compiled program
        state = initial_states(algorithm, jax.random.fold_in(rng_key, 0), num_chains=num_chains)
    results, spent, i, shown = [], 0, 0, 0
    live = progress and sys.stderr.isatty()
    while spent < budget and (cap is None or i * segment < cap):
        r = sample(algorithm, jax.random.fold_in(rng_key, i), num_chains=num_chains,
                   num_steps=segment, progress=False, initial_state=state)
        results.append(r)
        state = r.final_state
        spent += int(np.asarray(core(r.infos).env_steps, np.int64).sum())
        i += 1
        tenth = min(10, 10 * spent // budget)
        if progress and (live or tenth > shown):  # one line a tenth of the budget off a terminal
            shown = tenth
            print(f"{chr(13) if live else ''}  {getattr(algorithm, 'kernel_name', 'sampling')}: "
                  f"{spent:,}/{budget:,} env steps", end="" if live else "\n", file=sys.stderr, flush=True)
    if live:
        print(file=sys.stderr)
    return _segments_joined(results, state, segment, budget, spent)


def _segments_joined(results: list, state, segment: int, budget: int, spent: int) -> SampleResult:
    """The segments' results as one run's: draws joined, the last state, the budget spent."""
    return results[0]._replace(
        positions=join_draws(*[r.positions for r in results]),
        infos=join_draws(*[r.infos for r in results]),
        final_state=state,
        metadata={**results[0].metadata, "num_steps": segment * len(results),
                  "env_step_budget": int(budget), "env_steps": spent,
                  "wall_time_s": float(np.sum([r.metadata["wall_time_s"] for r in results]))},
    )


def _joined(first: SampleResult, rest: SampleResult, budget: int, hyper: dict) -> SampleResult:
    """The exploration's and the exact phase's runs as one result (``phases.explore_in_budget``),
    recorded with the kernel's own hyperparameters and the exploration's length in steps."""
    explored = int(first.positions.shape[1])
    h = {**hyper, "explore_steps": explored}
    total = explored + int(rest.positions.shape[1])
    return rest._replace(
        positions=join_draws(first.positions, rest.positions), infos=join_draws(first.infos, rest.infos),
        initial_positions=first.initial_positions,
        metadata={**rest.metadata, "hyperparameters": h, "num_steps": total, "env_step_budget": int(budget),
                  "env_steps": first.metadata["env_steps"] + rest.metadata["env_steps"],
                  "phases": {"exploration": [0, explored], "exact": [explored, total]},
                  "wall_time_s": first.metadata["wall_time_s"] + rest.metadata["wall_time_s"]})
