"""The tempered SMC driver: independent populations, each annealed level by level to the target.

Each population runs alone (its own key, its own adaptive path of temperatures and episode
counts), so the populations are independent samples of the same target: ArviZ's chains, their
final particles its draws, and R-hat and ESS across populations keep their meaning. A level is
one compiled program per shape (particles x episodes); the host loop between levels decides
whether the episodes grow (``kernels.smc_model.next_num_episodes``), and ends a population at
lambda = 1 with N episodes, after ``final_moves`` more moves there.
"""

from __future__ import annotations

import math
import time
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from ..kernels.base import is_smc, plain
from ..kernels.hyperparameters import count
from ..kernels.smc_model import SMCAlgorithm, next_num_episodes
from ..keys import as_key

__all__ = ["LEVEL_FIELDS", "SMCResult", "sample_smc"]

# per level of each population: what the report and InferenceData's "smc_levels" group keep
LEVEL_FIELDS = ("temperature", "tempering", "ess", "acceptance_rate", "log_evidence", "num_episodes",
                "env_steps", "scale", "distinct", "kind")
KINDS = {"level": 0, "extend": 1, "final": 2}  # a tempering level, more episodes, a move at the target


class SMCResult(NamedTuple):
    """What ``sample_smc`` returns (``diagnostics.to_inference_data`` reads it).

    Attributes
    ----------
    positions : Array
        ``[population, particle, D]``: the final particles.
    log_estimate : Array
        ``[population, particle]`` l at the target.
    log_prior : Array
        ``[population, particle]``.
    mean_return, mean_length : Array
        ``[population, particle]`` over each particle's stored episodes (undiscounted).
    particle_acceptance : Array
        ``[population, particle]``: each final particle's accepted share of the last moves.
    log_evidence : Array
        ``[population]`` log Z_hat of the target relative to q0 (the prior's normalisation as
        given).
    env_steps : Array
        ``[population]`` env steps simulated.
    levels : dict
        ``LEVEL_FIELDS`` -> ``[population, step]`` arrays (NaN / -1 past a population's end).
    reached_target : Array
        ``[population]`` bool: lambda = 1 with N episodes before ``max_levels``.
    metadata : dict
        Kernel, hyperparameters, sizes, wall time.
    """

    positions: Any
    log_estimate: Any
    log_prior: Any
    mean_return: Any
    mean_length: Any
    particle_acceptance: Any
    log_evidence: Any
    env_steps: Any
    levels: dict
    reached_target: Any
    metadata: dict


_JIT: dict = {}


def _jitted(algo: SMCAlgorithm, name: str):
    key = (id(algo), name)
    if key not in _JIT:
        if len(_JIT) > 32:
            _JIT.clear()
        fn = {"init": algo.init, "step": algo.step, "noise_sd": algo.noise_sd}.get(name)
        _JIT[key] = (algo, jax.jit(fn) if fn is not None else jax.jit(algo.extend, static_argnums=2))
    return _JIT[key][1]


def _distinct(position: jax.Array) -> int:
    return int(len(np.unique(np.asarray(position), axis=0)))


def _population(algo: SMCAlgorithm, rng_key, bar) -> tuple:
    """One population from q0 to the target; (final state, its last moves' info, the levels' rows,
    reached, env steps)."""
    init, step, extend, noise_sd = (_jitted(algo, n) for n in ("init", "step", "extend", "noise_sd"))
    k_init, k_run = jax.random.split(rng_key)
    state, steps = init(k_init)
    total = int(steps)
    rows: list[dict] = []
    temperature = float(algo.temperature)

    def record(info, kind: str):
        nonlocal total
        total += int(info.env_steps)
        lam = float(info.tempering)
        rows.append(dict(tempering=lam, temperature=temperature / lam if lam > 0 else math.inf,
                         ess=float(info.ess), acceptance_rate=float(info.acceptance_rate),
                         log_evidence=float(state.log_evidence), num_episodes=int(state.values.shape[1]),
                         env_steps=int(info.env_steps), scale=float(info.scale), distinct=_distinct(state.position),
                         kind=KINDS[kind]))

    last = None
    i = 0
    while len(rows) < algo.max_levels:
        n = int(state.values.shape[1])
        if float(state.tempering) >= 1.0 and n >= algo.num_episodes:
            break
        state, info = step(jax.random.fold_in(k_run, i), state, 1.0)
        i += 1
        record(info, "level")
        last = info
        if bar is not None:
            bar.update(int(1000 * float(state.tempering)) - bar.n)
        grown = next_num_episodes(n, algo.num_episodes, float(state.tempering), np.asarray(noise_sd(state)),
                                  algo.target_sd)
        if grown > n:
            state, info = extend(jax.random.fold_in(k_run, i), state, grown - n)
            i += 1
            record(info, "extend")
    reached = bool(float(state.tempering) >= 1.0 and int(state.values.shape[1]) >= algo.num_episodes)
    acc = np.zeros(algo.num_particles)
    moves = 0
    for _ in range(math.ceil(algo.final_moves / algo.num_moves)):
        state, info = step(jax.random.fold_in(k_run, i), state, 1.0)
        i += 1
        record(info, "final")
        acc, moves, last = acc + np.asarray(info.particle_acceptance), moves + 1, info
    if moves == 0 and last is not None:
        acc, moves = np.asarray(last.particle_acceptance), 1
    return state, acc / max(moves, 1), rows, reached, total


def sample_smc(algorithm, rng_key, *, num_populations: int = 4, progress: bool = True) -> SMCResult:
    """Run ``num_populations`` independent populations of a tempered SMC kernel (``cm.smc``).

    Parameters
    ----------
    algorithm : ModelAlgorithm
        ``cm.smc(model, ...)`` (kernel ``smc``).
    rng_key : Array
        Typed or raw; population p uses ``fold_in(key, p)``.
    num_populations : int
        ArviZ's chains (>= 1; 4 or more for R-hat).
    progress : bool
        A bar per population over lambda (0 to 1000 per mille).

    Returns
    -------
    SMCResult
    """
    if not is_smc(algorithm):
        raise ValueError(f"sample_smc runs a tempered SMC kernel (cm.smc), got "
                         f"{getattr(algorithm, 'kernel_name', type(algorithm).__name__)}")
    num_populations = count("num_populations", num_populations)
    algo = plain(algorithm)
    key = as_key(rng_key)
    t0 = time.time()
    finals, accs, all_rows, reached, steps = [], [], [], [], []
    for p in range(num_populations):
        bar = tqdm(total=1000, desc=f"smc population {p}", unit="‰", dynamic_ncols=True) if progress else None
        state, acc, rows, ok, total = _population(algo, jax.random.fold_in(key, p), bar)
        if bar is not None:
            bar.close()
        finals.append(state), accs.append(acc), all_rows.append(rows), reached.append(ok), steps.append(total)
    width = max(len(r) for r in all_rows)
    levels = {}
    for f in LEVEL_FIELDS:
        fill = -1 if f in ("num_episodes", "env_steps", "distinct", "kind") else np.nan
        levels[f] = np.array([[r[f] for r in rows] + [fill] * (width - len(rows)) for rows in all_rows])
    stack = lambda get: np.stack([np.asarray(get(s)) for s in finals])  # noqa: E731
    hyper = dict(getattr(algorithm, "hyperparameters", {}))
    meta = dict(kernel="smc", hyperparameters=hyper, num_populations=num_populations,
                num_particles=algo.num_particles, wall_time_s=time.time() - t0,
                model=getattr(getattr(algorithm, "model", None), "name", None))
    return SMCResult(
        positions=jnp.asarray(stack(lambda s: s.position)),
        log_estimate=stack(lambda s: s.log_estimate),
        log_prior=stack(lambda s: s.log_prior),
        mean_return=stack(lambda s: s.extras["returns"].mean(axis=1)),
        mean_length=stack(lambda s: s.extras["lengths"].mean(axis=1)),
        particle_acceptance=np.stack(accs),
        log_evidence=stack(lambda s: s.log_evidence),
        env_steps=np.asarray(steps, np.int64),
        levels=levels,
        reached_target=np.asarray(reached),
        metadata=meta,
    )
