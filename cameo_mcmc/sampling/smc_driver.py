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
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from ..kernels import specs
from ..kernels.base import is_smc, plain
from ..kernels.hyperparameters import count
from ..kernels.smc_model import SMCAlgorithm, next_num_episodes
from ..keys import as_key
from . import checkpoint as ckpt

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


def _round_cost(rows: list, n: int) -> float:
    """A round of moves' env steps with n episodes, from the last round of moves (a level or a
    final round) scaled by n over its episodes."""
    moved = [r for r in rows if r["kind"] != KINDS["extend"]]
    return moved[-1]["env_steps"] * n / moved[-1]["num_episodes"] if moved else 0.0


class _Progress(NamedTuple):
    """Where a population is: what a checkpoint holds and a resume starts from."""

    state: Any
    rows: list
    env_steps: int
    index: int  # the steps' keys are fold_in(key, index)
    accepted: Any  # [M]: the final moves' per-particle acceptance, summed
    final_rounds: int


def _population(algo: SMCAlgorithm, rng_key, bar, start: _Progress | None = None, save=None,
                watch=None) -> _Progress:
    """One population from q0 to the target, then ``final_moves`` moves there; ``save(progress)``
    after every pass of the loop (a level or a round of final moves, and a growth of the episodes
    after it), ``watch(state, row, env_steps)`` after every step."""
    init, step, extend, noise_sd = (_jitted(algo, n) for n in ("init", "step", "extend", "noise_sd"))
    k_init, k_run = jax.random.split(rng_key)
    if start is None:
        state, steps = init(k_init)
        start = _Progress(state, [], int(steps), 0, np.zeros(algo.num_particles), 0)
    state, rows, total, i, accepted, finals = start
    rounds = math.ceil(algo.final_moves / algo.num_moves)

    def record(info, kind: str):
        lam = float(info.tempering)
        rows.append(dict(tempering=lam, temperature=algo.temperature / lam if lam > 0 else math.inf,
                         ess=float(info.ess), acceptance_rate=float(info.move_acceptance),
                         log_evidence=float(state.log_evidence), num_episodes=int(state.values.shape[1]),
                         env_steps=int(info.level_env_steps), scale=float(info.scale), distinct=_distinct(state.position),
                         kind=KINDS[kind]))
        if watch is not None:
            watch(state, rows[-1], total + int(info.level_env_steps))
        return total + int(info.level_env_steps)

    while True:
        n = int(state.values.shape[1])
        at_target = float(state.tempering) >= 1.0 and n >= algo.num_episodes
        spent = algo.max_env_steps is not None and total >= algo.max_env_steps
        if at_target and algo.max_env_steps is not None:  # the next round would pass the budget
            spent = spent or total + _round_cost(rows, n) > algo.max_env_steps
        if (at_target and finals >= rounds) or (not at_target and len(rows) >= algo.max_levels) or spent:
            break
        state, info = step(jax.random.fold_in(k_run, i), state, 1.0)
        i += 1
        total = record(info, "final" if at_target else "level")
        if at_target:
            accepted, finals = accepted + np.asarray(info.particle_acceptance), finals + 1
        elif n < algo.num_episodes:  # the episodes may grow (the jackknife reads the particles' own)
            grown = next_num_episodes(n, algo.num_episodes, float(state.tempering), np.asarray(noise_sd(state)),
                                      algo.target_sd)
            if grown > n:
                state, info = extend(jax.random.fold_in(k_run, i), state, grown - n)
                i += 1
                total = record(info, "extend")
        if bar is not None:
            bar.update(int(1000 * float(state.tempering)) - bar.n)
        if save is not None:
            save(_Progress(state, rows, total, i, accepted, finals))
    return _Progress(state, rows, total, i, accepted, finals)


def _identity(algorithm, rng_key, num_populations: int) -> dict:
    from ..files import jsonable

    return {"kernel": "smc", "hyperparameters": jsonable(dict(getattr(algorithm, "hyperparameters", {}))),
            "num_populations": int(num_populations), "key": np.asarray(jax.random.key_data(rng_key)).tolist(),
            "model": getattr(getattr(algorithm, "model", None), "name", None)}


def _save(folder, identity: dict, done: list, current: _Progress | None) -> None:
    trees, meta = {}, {"identity": identity, "done": len(done), "rows": [], "env_steps": [], "index": [],
                       "final_rounds": []}
    for p, progress in enumerate(done + ([current] if current is not None else [])):
        trees[f"state_{p}"] = progress.state
        trees[f"accepted_{p}"] = np.asarray(progress.accepted)
        meta["rows"].append(progress.rows)
        meta["env_steps"].append(progress.env_steps)
        meta["index"].append(progress.index)
        meta["final_rounds"].append(progress.final_rounds)
    ckpt.save(folder, meta, trees)


def _load(folder, algo: SMCAlgorithm, identity: dict) -> tuple[list, _Progress | None]:
    meta, trees = ckpt.load(folder)
    if meta.get("identity") != identity:
        raise ValueError(f"the checkpoint in {folder} is another run's (kernel, hyperparameters, populations "
                         f"or key differ): resume with the run's own arguments, or use another folder")
    template = jax.eval_shape(algo.init, jax.random.key(0))[0]
    treedef = jax.tree.structure(template)
    out = []
    for p in range(len(meta["rows"])):
        leaves = trees[f"state_{p}"]
        if len(leaves) != treedef.num_leaves:
            raise ValueError(f"the checkpoint in {folder} does not hold this kernel's state")
        state = jax.tree.unflatten(treedef, [jnp.asarray(x) for x in leaves])
        out.append(_Progress(state, meta["rows"][p], int(meta["env_steps"][p]), int(meta["index"][p]),
                             np.asarray(trees[f"accepted_{p}"][0]), int(meta["final_rounds"][p])))
    done = int(meta["done"])
    return out[:done], (out[done] if len(out) > done else None)


def sample_smc(algorithm, rng_key, *, num_populations: int = 4, progress: bool = True,
               checkpoint: str | None = None, callback: Callable | None = None,
               engine: str | None = None) -> SMCResult:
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
    checkpoint : str, optional
        A folder: the run is saved there after every level (atomically, ``sampling.checkpoint``'s
        format: no pickle), and a run started with a checkpoint there resumes from it, the same
        particles bit for bit as an uninterrupted run.
    callback : callable, optional
        ``callback(population, state, row, env_steps)`` after every step (a level, a growth of
        the episodes, a round of final moves): the population's index, its ``SMCState``, the
        step's ``LEVEL_FIELDS`` row and the population's env steps so far (e.g. to score the
        particles along the way: ``benchmarks/smc_study.py --first``). It does not change the run.
    engine : str, optional
        What runs the episodes, as in ``sample`` (default: the kernel's).

    Returns
    -------
    SMCResult
    """
    if not is_smc(algorithm):
        raise ValueError(f"sample_smc runs a tempered SMC kernel (cm.smc), got "
                         f"{getattr(algorithm, 'kernel_name', type(algorithm).__name__)}")
    num_populations = count("num_populations", num_populations)
    algorithm = specs.with_engine(algorithm, engine)
    algo = plain(algorithm)
    key = as_key(rng_key)
    identity = _identity(algorithm, key, num_populations)
    done, current = ([], None)
    if checkpoint is not None and ckpt.exists(checkpoint):
        done, current = _load(checkpoint, algo, identity)
    t0 = time.time()
    for p in range(len(done), num_populations):
        bar = tqdm(total=1000, desc=f"smc population {p}", unit="‰", dynamic_ncols=True) if progress else None
        save = None if checkpoint is None else (lambda prog, done=done: _save(checkpoint, identity, done, prog))
        watch = None if callback is None else (lambda state, row, steps, p=p: callback(p, state, row, steps))
        result = _population(algo, jax.random.fold_in(key, p), bar, current, save, watch)
        current = None
        if bar is not None:
            bar.close()
        done.append(result)
        if checkpoint is not None:
            _save(checkpoint, identity, done, None)
    return _result(algorithm, algo, done, time.time() - t0)


def _result(algorithm, algo: SMCAlgorithm, done: list, wall: float) -> SMCResult:
    width = max(len(r.rows) for r in done)
    levels = {}
    for f in LEVEL_FIELDS:
        fill = -1 if f in ("num_episodes", "env_steps", "distinct", "kind") else np.nan
        levels[f] = np.array([[row[f] for row in r.rows] + [fill] * (width - len(r.rows)) for r in done])
    finals = [r.state for r in done]
    stack = lambda get: np.stack([np.asarray(get(s)) for s in finals])  # noqa: E731
    reached = [bool(float(s.tempering) >= 1.0 and int(s.values.shape[1]) >= algo.num_episodes) for s in finals]
    hyper = dict(getattr(algorithm, "hyperparameters", {}))
    meta = dict(kernel="smc", hyperparameters=hyper, num_populations=len(done), num_particles=algo.num_particles,
                wall_time_s=wall, model=getattr(getattr(algorithm, "model", None), "name", None))
    return SMCResult(
        positions=jnp.asarray(stack(lambda s: s.position)),
        log_estimate=stack(lambda s: s.log_estimate),
        log_prior=stack(lambda s: s.log_prior),
        mean_return=stack(lambda s: s.extras["returns"].mean(axis=1)),
        mean_length=stack(lambda s: s.extras["lengths"].mean(axis=1)),
        particle_acceptance=np.stack([r.accepted / max(r.final_rounds, 1) for r in done]),
        log_evidence=stack(lambda s: s.log_evidence),
        env_steps=np.asarray([r.env_steps for r in done], np.int64),
        levels=levels,
        reached_target=np.asarray(reached),
        metadata=meta,
    )
