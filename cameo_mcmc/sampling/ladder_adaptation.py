"""Parallel tempering's driver: the ladder adapted from preliminary runs, then a fixed-ladder
run (``kernels.parallel_tempering`` is the kernel; this module runs it)."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import numpy as np

from ..envs.base import Array
from ..kernels.base import core
from ..kernels.parallel_tempering import (TemperingState, check_betas, communication_barrier, equalise, ladder,
                                         rescale, retemper)
from ..kernels.tempered_model import tempered
from .driver import sample


class Adaptation(NamedTuple):
    betas: np.ndarray  # the ladder for the sampling run
    state: TemperingState  # the chains, on that ladder: ``sample(..., initial_state=state)``
    rejection: np.ndarray  # [K-1] of the last round (on the previous ladder)
    barrier: float  # Lambda(1) estimated in the last round
    suggested_levels: int  # 2 Lambda + 1, rounded up (Syed et al.: K ~ 2 Lambda)
    env_steps: int  # spent by the preliminary rounds (count them in any budget)
    history: list  # per round: betas, rejection, barrier (and scales, acceptance when adapted)
    scales: np.ndarray  # [K] each level's proposal scale (multiples of sigma) for the sampling run


SCALE_BOUNDS = (0.05, 20.0)  # an adapted level scale stays within these multiples of sigma


def check_level_acceptance(value: Any, name: str = "level_acceptance") -> None:
    """``adapt``'s target acceptance for the level scales: None (off) or a number in (0, 1)."""
    if value is not None and not (isinstance(value, (int, float)) and not isinstance(value, bool)
                                  and 0 < value < 1):
        raise ValueError(f"{name} must be a number in (0, 1) or None, got {value!r}")


def scale_update(scales: Any, acceptance: Any, target: float) -> np.ndarray:
    """One round's fixed-gain step on each level's log scale: log s_k += 2 (a_k - target),
    a_k the level's mean MH acceptance probability over the round's steps and chains
    (pooled), bounded to ``SCALE_BOUNDS``. Too few acceptances shrink a level's moves, too
    many grow them; the few rounds of the ladder's adaptation are all the steps it takes."""
    s = np.asarray(scales, np.float64) * np.exp(2.0 * (np.asarray(acceptance, np.float64) - target))
    return np.clip(s, *SCALE_BOUNDS)


def adapt(model, rng_key: Array, *, kernel: str = "pm", num_chains: int, num_levels: int = 8,
          rounds: int = 4, num_steps: int = 50, betas: Any = None, min_beta: float = 1e-3,
          reference: Any = None, level_acceptance: float | None = None, **hyper: Any) -> Adaptation:
    """Preliminary NRPT rounds that re-space the ladder to equal swap rejection rates after
    each (``equalise``); round r runs 2^r segments of ``num_steps`` (one compiled program:
    the kernel reads the ladder from the state). With ``level_acceptance=A`` (e.g. 0.25) each
    level's proposal scale is adapted too, after each round, toward local-move acceptance A
    (``scale_update``; Sherlock et al. 2015 put the optimum of a noisy pseudo-marginal random
    walk near 0.07-0.25). The chains continue from round to round; their draws are discarded.
    Sample afterwards with ``tempered(model, kernel, betas=a.betas, ...)`` from
    ``initial_state=a.state`` (which carries ``a.scales``): a fixed ladder and fixed scales,
    a fixed kernel on a fixed target."""
    b = check_betas(ladder(num_levels, min_beta) if betas is None else betas)
    check_level_acceptance(level_acceptance)
    algo = tempered(model, kernel, betas=b, reference=reference, **hyper)
    state, spent, history, seg = None, 0, [], 0
    rej, lam, scales = np.zeros(len(b) - 1), 0.0, np.ones(len(b))
    for r in range(int(rounds)):
        rates, accept = [], []
        for _ in range(2 ** r):
            res = sample(algo, jax.random.fold_in(rng_key, seg), num_chains=num_chains,
                         num_steps=int(num_steps), progress=False, initial_state=state)
            seg += 1
            state = res.final_state
            spent += int(np.asarray(core(res.infos).env_steps, np.int64).sum())
            accept.append(np.asarray(res.infos.level_acceptance_rate).reshape(-1, len(b)))
            if len(b) > 1:  # one level has no pairs: nothing to adapt
                rates.append(np.asarray(res.infos.swap_rate).reshape(-1, len(b) - 1))
        if len(b) > 1:
            rej = 1.0 - np.concatenate(rates).mean(axis=0)
        lam = float(communication_barrier(b, rej)[-1])
        record = {"betas": b.tolist(), "rejection": rej.tolist(), "barrier": lam}
        if level_acceptance is not None:
            acc = np.concatenate(accept).mean(axis=0)
            record.update(scales=scales.tolist(), acceptance=acc.tolist())
            # the scales belong to the levels' positions on the ladder, which equalise moves;
            # a level keeps its index (the ladder's shape, hot to cold, is what they follow)
            scales = scale_update(scales, acc, float(level_acceptance))
        history.append(record)
        b = equalise(b, rej)
        state = rescale(retemper(algo, state, b), scales)
    return Adaptation(b, state, rej, lam, int(np.ceil(2 * lam + 1)), spent, history, scales)


def sample_tempered(model, rng_key: Array, *, kernel: str = "pm", num_chains: int, num_steps: int,
                    num_levels: int = 8, rounds: int = 3, round_steps: int = 50, betas: Any = None,
                    min_beta: float = 1e-3, reference: Any = None, progress: bool = False,
                    evaluation_episodes: int = 0, checkpoint: str | None = None,
                    checkpoint_every: int | None = None, level_acceptance: float | None = None,
                    **hyper: Any):
    """``adapt`` the ladder (``rounds`` preliminary rounds, keys ``fold_in(rng_key, 0)``),
    then ``sample`` ``num_steps`` on the fixed ladder from the adapted chains (key
    ``fold_in(rng_key, 1)``); ``level_acceptance`` adapts each level's scale in the rounds
    (``adapt``), frozen for the sampling run. ``metadata["tempering_adaptation"]`` records the rounds and
    their env steps; ``metadata["adaptation_env_steps"]`` is what to add to the sampling
    run's env steps when comparing budgets. ``checkpoint``/``checkpoint_every`` checkpoint
    the sampling run (``sample``'s); on resume the adaptation is recomputed (deterministic,
    same keys, same ladder) and the sampling run continues from its checkpoint."""
    if betas is None:
        betas = ladder(num_levels, min_beta)
        if reference is not None and len(betas) > 1:  # a proper reference: start the ladder at 0
            betas = np.r_[0.0, ladder(num_levels - 1, min_beta)] if num_levels > 2 else np.r_[0.0, 1.0]
    a = adapt(model, jax.random.fold_in(rng_key, 0), kernel=kernel, num_chains=num_chains,
              betas=betas, rounds=rounds, num_steps=round_steps, reference=reference,
              level_acceptance=level_acceptance, **hyper)
    algo = tempered(model, kernel, betas=a.betas, reference=reference, **hyper)
    res = sample(algo, jax.random.fold_in(rng_key, 1), num_chains=num_chains, num_steps=num_steps,
                 progress=progress, evaluation_episodes=evaluation_episodes, initial_state=a.state,
                 checkpoint=checkpoint, checkpoint_every=checkpoint_every)
    adaptation = {"rounds": a.history, "env_steps": a.env_steps, "barrier": a.barrier,
                  "suggested_levels": a.suggested_levels, "round_steps": int(round_steps),
                  "level_acceptance": level_acceptance, "scales": a.scales.tolist()}
    return res._replace(metadata={**res.metadata, "tempering_adaptation": adaptation,
                                  "adaptation_env_steps": int(a.env_steps)})
