"""Choosing N, the episodes per estimate, from the noise of the log-estimate.

The exact pseudo-marginal chain mixes well when the sd of log U_N at the points it visits is
about 1.0-1.7 (Doucet, Pitt, Deligiannidis & Kohn 2015, "Efficient implementation of Markov
chain Monte Carlo when using an unbiased likelihood estimator": optimal near 1.2 for a good
proposal, 1.0-1.7 across their settings). Far above, a lucky over-estimate makes the chain
stick (the symptom on cartpole at N = 20, T = 1); far below, episodes are wasted.

``tune_num_episodes(model, thetas)`` measures that sd at representative thetas (e.g. the
draws of a short run) for candidate N and returns the smallest N whose sd (median over the
thetas) is at most the upper end of the range. For a model, one pool of
``num_repeats x max(candidates)`` fresh episodes per theta serves every N: the estimate at N
uses ``num_repeats`` disjoint groups of N of them (log U_N = logsumexp(G_i / T) - log N).
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from scipy.special import logsumexp

from ..keys import as_key
from .estimators import UTILITIES
from .rollout import EVALUATION_BLOCK, batched_rollout

EFFICIENT_SD = (1.0, 1.7)
CANDIDATES = (1, 2, 5, 10, 20, 50, 100, 200)


class NumEpisodesChoice(NamedTuple):
    num_episodes: int  # the choice: the smallest candidate with sd <= target_sd[1]
    reached: bool  # whether some candidate reached the range (else the largest is returned)
    candidates: tuple[int, ...]
    sd: np.ndarray  # [candidate, theta]: sd of log U_N over the repeats
    target_sd: tuple[float, float]

    def table(self):
        """A ``pandas.DataFrame``, one row per N: the median, min and max over the thetas of
        the sd of log U_N, and where the median falls against the efficient range."""
        import pandas as pd

        med = np.median(self.sd, axis=1)
        lo, hi = self.target_sd
        where = np.where(med > hi, "above", np.where(med < lo, "below", "in range"))
        return pd.DataFrame({"N": self.candidates, "sd_median": med, "sd_min": self.sd.min(axis=1),
                             "sd_max": self.sd.max(axis=1), "range": where,
                             "chosen": [n == self.num_episodes for n in self.candidates]}).set_index("N")


def check_target_sd(target_sd: Any) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in target_sd)
    except (TypeError, ValueError):
        raise ValueError(f"target_sd must be a pair (low, high) of sds, got {target_sd!r}") from None
    if not 0 < lo < hi < np.inf:
        raise ValueError(f"target_sd must satisfy 0 < low < high, got {target_sd!r}")
    return lo, hi


def log_estimate_sd_model(model, thetas, key, candidates: Sequence[int], num_repeats: int, *,
                          temperature: float, gamma: float, pool_episodes: int = 0,
                          utility: str = "mean-exp") -> np.ndarray:
    """``[candidate, theta]`` sd of log U_N, from one pool of ``num_repeats * max(candidates)``
    episodes per theta, simulated ``pool_episodes`` at a time (default 100, the final
    policies' evaluation: its compiled program serves here too)."""
    need = num_repeats * max(candidates)
    per_call = pool_episodes or 100
    copies = -(-need // per_call)
    pool = batched_rollout(model.env, model.policy, per_call)
    keys = jax.random.split(key, len(thetas))
    out = np.zeros((len(candidates), len(thetas)))
    thetas = np.asarray(thetas, np.float32)
    group = max(1, EVALUATION_BLOCK // copies)  # thetas per call: a few at a time (memory), blocks filled
    for start in range(0, len(thetas), group):
        js = range(start, min(start + group, len(thetas)))
        tiled = jnp.repeat(jnp.asarray(thetas[start:js[-1] + 1]), copies, axis=0)
        sub = jnp.concatenate([jax.random.split(keys[j], copies) for j in js])
        returns = np.asarray(pool(tiled, sub).returns(gamma), np.float64).reshape(len(js), -1)[:, :need]
        for j, g in zip(js, returns):
            _sd_of_candidates(out, j, g, candidates, num_repeats, temperature, utility)
    return out


def _sd_of_candidates(out, j, g, candidates, num_repeats, temperature, utility) -> None:
    """``out[:, j]``: the sd of log U_N for each N, from theta j's returns ``g`` (host arithmetic)."""
    for i, n in enumerate(candidates):
        terms = g[: num_repeats * n].reshape(num_repeats, n) / temperature
        log_u = terms.mean(axis=1) if utility == "exp-mean" else logsumexp(terms, axis=1) - np.log(n)
        out[i, j] = float(np.std(log_u, ddof=1))


def log_estimate_sd_fn(log_estimate_fn: Callable, thetas, key, candidates: Sequence[int],
                       num_repeats: int) -> np.ndarray:
    """The same for any ``log_estimate_fn(rng_key, theta, num_episodes) -> log U_N``."""
    out = np.zeros((len(candidates), len(thetas)))
    for i, n in enumerate(candidates):
        f = jax.jit(jax.vmap(jax.vmap(lambda k, th: log_estimate_fn(k, th, n), (0, None)), (0, 0)))
        keys = jax.random.split(jax.random.fold_in(key, n), (len(thetas), num_repeats))
        out[i] = np.asarray(jnp.std(f(keys, jnp.asarray(thetas)), axis=1, ddof=1))
    return out


def tune_num_episodes(target, thetas, *, rng_key=None, target_sd: tuple[float, float] = EFFICIENT_SD,
                      candidates: Sequence[int] = CANDIDATES, num_repeats: int = 32,
                      temperature: float | None = None, gamma: float | None = None,
                      utility: str | None = None) -> NumEpisodesChoice:
    """The smallest N in ``candidates`` whose sd of log U_N, median over ``thetas``
    (``[M, D]``), is at most ``target_sd[1]`` (module docstring).

    ``target``: a model (``cameo_mcmc.models.get``; its temperature, gamma and ``utility``
    (``episodes.estimators.log_utility``) unless given), or
    a function ``log_estimate_fn(rng_key, theta, num_episodes) -> log-estimate``.
    ``rng_key`` defaults to ``jax.random.key(0)``. When no candidate reaches the range the
    largest is returned with ``reached=False``: returns that spread over many units of T need
    more episodes than any candidate, a larger T or a correlated kernel.
    """
    lo, hi = check_target_sd(target_sd)
    try:
        given = list(candidates)
    except TypeError:
        raise ValueError(f"candidates must be a sequence of integers >= 1, got {candidates!r}") from None
    if not given or not all(isinstance(n, (int, np.integer)) and not isinstance(n, bool) and n >= 1 for n in given):
        raise ValueError(f"candidates must be integers >= 1, got {candidates!r}")
    cands = tuple(sorted({int(n) for n in given}))
    if isinstance(num_repeats, bool) or not isinstance(num_repeats, int) or num_repeats < 2:
        raise ValueError(f"num_repeats must be an integer >= 2 (an sd needs two estimates), got {num_repeats!r}")
    thetas = np.asarray(thetas, np.float32)
    if thetas.ndim == 1:
        thetas = thetas[None]
    if thetas.ndim != 2 or len(thetas) == 0:
        raise ValueError(f"thetas must be [M, num_params] with M >= 1, got shape {thetas.shape}")
    key = jax.random.key(0) if rng_key is None else as_key(rng_key, "rng_key")
    if callable(target) and not hasattr(target, "env"):
        sd = log_estimate_sd_fn(target, thetas, key, cands, num_repeats)
    else:
        target.policy.check_theta(thetas)
        try:
            t = float(target.defaults["temperature"] if temperature is None else temperature)
            g = float(target.defaults.get("gamma", 1.0) if gamma is None else gamma)
        except (TypeError, ValueError):
            raise ValueError(f"temperature and gamma must be numbers, got {temperature!r}, {gamma!r}") from None
        if not (np.isfinite(t) and t > 0):
            raise ValueError(f"temperature must be a finite number > 0, got {temperature!r}")
        if not 0 < g <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {gamma!r}")
        u = target.defaults.get("utility", "mean-exp") if utility is None else utility
        if u not in UTILITIES:
            raise ValueError(f"utility must be one of {UTILITIES}, got {utility!r}")
        sd = log_estimate_sd_model(target, thetas, key, cands, num_repeats, temperature=t, gamma=g, utility=u)
    med = np.median(sd, axis=1)
    ok = np.nonzero(med <= hi)[0]
    chosen = cands[int(ok[0])] if len(ok) else cands[-1]
    return NumEpisodesChoice(chosen, bool(len(ok)), cands, sd, (lo, hi))
