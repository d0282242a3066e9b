"""Parallel tempering's driver: the ladder adapted from preliminary runs, then a fixed-ladder
run (``kernels.tempering`` is the kernel; this module runs it)."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import numpy as np

from ..envs.base import Array
from ..kernels.base import core
from ..kernels.tempering import TemperingState, check_betas, communication_barrier, equalise, ladder, retemper, tempered
from .driver import sample


class Adaptation(NamedTuple):
    betas: np.ndarray  # the ladder for the sampling run
    state: TemperingState  # the chains, on that ladder: ``sample(..., initial_state=state)``
    rejection: np.ndarray  # [K-1] of the last round (on the previous ladder)
    barrier: float  # Lambda(1) estimated in the last round
    suggested_levels: int  # 2 Lambda + 1, rounded up (Syed et al.: K ~ 2 Lambda)
    env_steps: int  # spent by the preliminary rounds (count them in any budget)
    history: list  # per round: betas, rejection, barrier


def adapt(model, rng_key: Array, *, kernel: str = "pm", num_chains: int, num_levels: int = 8,
          rounds: int = 4, num_steps: int = 50, betas: Any = None, min_beta: float = 1e-3,
          reference: Any = None, **hyper: Any) -> Adaptation:
    """Preliminary NRPT rounds that re-space the ladder to equal swap rejection rates after
    each (``equalise``); round r runs 2^r segments of ``num_steps`` (one compiled program:
    the kernel reads the ladder from the state). The chains continue from round to round;
    their draws are discarded. Sample afterwards with ``tempered(model, kernel,
    betas=a.betas, ...)`` from ``initial_state=a.state``: a fixed ladder, a fixed target."""
    b = check_betas(ladder(num_levels, min_beta) if betas is None else betas)
    algo = tempered(model, kernel, betas=b, reference=reference, **hyper)
    state, spent, history, seg = None, 0, [], 0
    rej, lam = np.zeros(len(b) - 1), 0.0
    for r in range(int(rounds)):
        rates = []
        for _ in range(2 ** r):
            res = sample(algo, jax.random.fold_in(rng_key, seg), num_chains=num_chains,
                         num_steps=int(num_steps), progress=False, initial_state=state)
            seg += 1
            state = res.final_state
            spent += int(np.asarray(core(res.infos).env_steps, np.int64).sum())
            if len(b) > 1:  # one level has no pairs: nothing to adapt
                rates.append(np.asarray(res.infos.swap_rate).reshape(-1, len(b) - 1))
        if len(b) > 1:
            rej = 1.0 - np.concatenate(rates).mean(axis=0)
        lam = float(communication_barrier(b, rej)[-1])
        history.append({"betas": b.tolist(), "rejection": rej.tolist(), "barrier": lam})
        b = equalise(b, rej)
        state = retemper(algo, state, b)
    return Adaptation(b, state, rej, lam, int(np.ceil(2 * lam + 1)), spent, history)


def sample_tempered(model, rng_key: Array, *, kernel: str = "pm", num_chains: int, num_steps: int,
                    num_levels: int = 8, rounds: int = 3, round_steps: int = 50, betas: Any = None,
                    min_beta: float = 1e-3, reference: Any = None, progress: bool = False,
                    evaluation_episodes: int = 0, checkpoint: str | None = None,
                    checkpoint_every: int | None = None, **hyper: Any):
    """``adapt`` the ladder (``rounds`` preliminary rounds, keys ``fold_in(rng_key, 0)``),
    then ``sample`` ``num_steps`` on the fixed ladder from the adapted chains (key
    ``fold_in(rng_key, 1)``). ``metadata["tempering_adaptation"]`` records the rounds and
    their env steps; ``metadata["adaptation_env_steps"]`` is what to add to the sampling
    run's env steps when comparing budgets. ``checkpoint``/``checkpoint_every`` checkpoint
    the sampling run (``sample``'s); on resume the adaptation is recomputed (deterministic,
    same keys, same ladder) and the sampling run continues from its checkpoint."""
    if betas is None:
        betas = ladder(num_levels, min_beta)
        if reference is not None and len(betas) > 1:  # a proper reference: start the ladder at 0
            betas = np.r_[0.0, ladder(num_levels - 1, min_beta)] if num_levels > 2 else np.r_[0.0, 1.0]
    a = adapt(model, jax.random.fold_in(rng_key, 0), kernel=kernel, num_chains=num_chains,
              betas=betas, rounds=rounds, num_steps=round_steps, reference=reference, **hyper)
    algo = tempered(model, kernel, betas=a.betas, reference=reference, **hyper)
    res = sample(algo, jax.random.fold_in(rng_key, 1), num_chains=num_chains, num_steps=num_steps,
                 progress=progress, evaluation_episodes=evaluation_episodes, initial_state=a.state,
                 checkpoint=checkpoint, checkpoint_every=checkpoint_every)
    adaptation = {"rounds": a.history, "env_steps": a.env_steps, "barrier": a.barrier,
                  "suggested_levels": a.suggested_levels, "round_steps": int(round_steps)}
    return res._replace(metadata={**res.metadata, "tempering_adaptation": adaptation,
                                  "adaptation_env_steps": int(a.env_steps)})
