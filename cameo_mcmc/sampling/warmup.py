"""Warmup: the random walk's proposal scale adapted, then frozen for the retained draws.

During warmup every chain proposes theta' = theta + s_c L z with its own scale s_c and a
shape L shared by the chains. After each step the scale moves by Robbins-Monro toward a
target acceptance (Andrieu & Thoms 2008, Sec. 4):

    log s_c <- log s_c + gamma_t (alpha_c,t - alpha*),   gamma_t = (t + 1)^(-kappa),

alpha the step's acceptance probability min(1, ratio). With ``covariance=True`` the shape is
the Cholesky factor of the positions' covariance pooled over all chains (Haario, Saksman &
Tamminen 2001, pooled as in Craiu, Rosenthal & Yang 2009), estimated over the second half of
the warmup steps so far (the early, far-from-target positions fall out), shrunk toward the
initial isotropic shape, and scaled by 2.38 / sqrt(D) (Roberts & Rosenthal 2001); without it
L = sigma I.

Warmup is not a Markov chain on the target: the kernel changes with the history. Its draws are
discarded. At the end the scale is frozen, one for all chains (the geometric mean of the
chains' scales), and the retained draws come from the fixed kernel of that scale only,
``sample`` from the warmed-up states: an exact pseudo-marginal chain when the kernel is
(``pm``, ``de`` is not adapted here). The acceptance that suits a noisy target is lower than
the 0.234 of an exact one: Sherlock, Thiery, Roberts & Rosenthal (2015) find 0.07 optimal for
the random-walk pseudo-marginal kernel at its optimal noise. The default target, 0.25, is not
tuned (docs/runs/status.md has what other targets did).
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from blackjax.base import SamplingAlgorithm

from ..envs.base import Array
from ..kernels.base import RANDOM_WALK, check_algorithm, core
from ..kernels.hyperparameters import count, number, positive
from ..keys import as_key, stream
from .budget import sample_budget
from .driver import sample

DEFAULT_TARGET_ACCEPTANCE = 0.25
KAPPA = 0.6  # gamma_t = (t + 1)^-kappa: sum gamma diverges, sum gamma^2 converges
LOG_SCALE_BOUND = float(np.log(10.0))  # s_c within [1/10, 10] x sigma: a chain on a plateau
# (flat returns: it accepts everything) would otherwise grow its scale without bound


class ScaleAdaptation(NamedTuple):
    """The warmup's adaptation state: a pytree carried through the scan."""

    log_scale: Array  # [chain] log s_c
    shape: Array  # [D, D] L, the shared shape of the moves (lower triangular)
    step: Array  # int32, warmup steps taken
    moments: Any  # (count, sum [D], sum of outer products [D, D]) of the pooled window


class Warmup(NamedTuple):
    sigma: Array  # the frozen proposal scale for the sampling run: a number or a scale matrix
    state: Any  # the chains after warmup: ``sample(..., initial_state=state)``
    log_scale: np.ndarray  # [chain] each chain's log s_c at the end of warmup
    acceptance: np.ndarray  # [chain] mean acceptance over the last half of warmup
    env_steps: int  # spent by warmup (count them in any budget)
    num_steps: int  # warmup MH steps
    segment_positions: np.ndarray  # [segment, chain, D] the chains at the end of each segment
    segment_env_steps: np.ndarray  # [segment, chain] each chain's env steps up to then


def _shape_update(a: ScaleAdaptation, positions: Array, sigma0: float, covariance: bool) -> ScaleAdaptation:
    """Add this step's positions to the pooled window; restart the window at each doubling
    of the step count (the second half of the history), and refresh L from it."""
    if not covariance:
        return a
    n, s1, s2 = a.moments
    t = a.step
    restart = (t & (t - 1)) == 0  # t a power of 2: keep only the steps since t
    n, s1, s2 = (jnp.where(restart, 0.0, n), jnp.where(restart, 0.0, s1), jnp.where(restart, 0.0, s2))
    n = n + positions.shape[0]
    s1 = s1 + positions.sum(0)
    s2 = s2 + positions.T @ positions
    d = positions.shape[1]
    mean = s1 / n
    cov = s2 / n - jnp.outer(mean, mean)
    w = n / (n + 10.0 * d)  # shrinkage toward sigma0^2 I while the window is small
    target = w * cov + (1 - w) * sigma0**2 * jnp.eye(d)
    chol = jnp.linalg.cholesky(target + 1e-8 * jnp.eye(d))
    ok = jnp.all(jnp.isfinite(chol)) & (n >= 2 * d)
    shape = jnp.where(ok, chol * 2.38 / jnp.sqrt(d) / sigma0, a.shape)
    return a._replace(shape=shape, moments=(n, s1, s2))


def _segment(make_algorithm: Callable, length: int, target: float, sigma0: float, covariance: bool):
    """One compiled program: ``length`` adaptive steps of every chain."""

    def run(states, adaptation: ScaleAdaptation, key):
        def one(carry, k):
            states, a = carry
            keys = jax.random.split(jax.random.fold_in(key, k), a.log_scale.shape[0])
            scales = sigma0 * jnp.exp(a.log_scale)
            sigmas = scales[:, None, None] * a.shape[None] if covariance else scales

            def step(key, state, sigma):
                return make_algorithm(sigma).step(key, state)

            states, infos = jax.vmap(step)(keys, states, sigmas)
            c = core(infos)
            gamma = (a.step.astype(jnp.float32) + 1.0) ** -KAPPA
            alpha = jnp.where(jnp.isfinite(c.acceptance_rate), c.acceptance_rate, 0.0)
            log_scale = jnp.clip(a.log_scale + gamma * (alpha - target), -LOG_SCALE_BOUND, LOG_SCALE_BOUND)
            a = a._replace(log_scale=log_scale, step=a.step + 1)
            a = _shape_update(a, states.position, sigma0, covariance)
            return (states, a), (alpha, c.env_steps)

        (states, adaptation), (alpha, env) = jax.lax.scan(one, (states, adaptation), jnp.arange(length))
        return states, adaptation, alpha, env

    return jax.jit(run)


def adapt_scale(make_algorithm: Callable[[Any], SamplingAlgorithm], rng_key: Array, *, num_chains: int,
                num_steps: int, initial_positions: Array, sigma: float,
                target_acceptance: float = DEFAULT_TARGET_ACCEPTANCE, covariance: bool = False,
                segment: int = 25, budget: int | None = None) -> Warmup:
    """Warmup of ``num_steps`` adaptive steps (module docstring); ``make_algorithm(sigma)``
    builds the random-walk kernel of a proposal scale (a number, or a scale matrix S: moves
    S z), traced inside the program. ``budget`` (env steps over all chains) ends the warmup
    early once spent (checked between segments of ``segment`` steps). Keys: init
    ``stream(rng_key, "init")``, segment i ``fold_in(rng_key, i)``."""
    rng_key = as_key(rng_key)
    num_chains, num_steps, segment = (count(n, v) for n, v in
                                      (("num_chains", num_chains), ("num_steps", num_steps), ("segment", segment)))
    target = number("target_acceptance", target_acceptance, "a number in (0, 1)")
    if not 0.0 < target < 1.0:
        raise ValueError(f"target_acceptance must be in (0, 1), got {target_acceptance!r}")
    sigma0 = positive("sigma", sigma)
    positions = jnp.asarray(initial_positions, jnp.float32)
    d = positions.shape[-1]
    first = make_algorithm(sigma0)
    check_algorithm(first, population=False)  # the warmup vmaps one chain's step
    init = first.init
    states = jax.vmap(init)(positions, jax.random.split(stream(rng_key, "init"), num_chains))
    a = ScaleAdaptation(jnp.zeros(num_chains, jnp.float32), jnp.eye(d, dtype=jnp.float32), jnp.int32(0),
                        (jnp.float32(0.0), jnp.zeros(d, jnp.float32), jnp.zeros((d, d), jnp.float32)))
    alphas, trace, env_trace, spent, done, i = [], [], [], 0, 0, 0
    programs: dict = {}
    while done < num_steps and (budget is None or spent < budget):
        length = min(segment, num_steps - done)
        if length not in programs:
            programs[length] = _segment(make_algorithm, length, target, sigma0, covariance)
        states, a, alpha, env = programs[length](states, a, jax.random.fold_in(rng_key, i))
        alphas.append(np.asarray(alpha))
        trace.append(np.asarray(states.position))
        env_trace.append(np.asarray(env, np.int64).sum(0))
        spent += int(np.asarray(env, np.int64).sum())
        done, i = done + length, i + 1
    alpha = np.concatenate(alphas)  # [step, chain]
    log_scale = np.asarray(a.log_scale)
    frozen = float(sigma0 * np.exp(log_scale.mean()))
    sigma_out = frozen if not covariance else np.asarray(a.shape, np.float64) * frozen
    return Warmup(sigma_out, states, log_scale, alpha[len(alpha) // 2:].mean(axis=0), spent, done,
                  np.stack(trace), np.cumsum(np.stack(env_trace), axis=0))


def sample_adapted(model, rng_key: Array, *, kernel: str = "pm", num_chains: int, num_steps: int | None = None,
                   warmup_steps: int, target_acceptance: float = DEFAULT_TARGET_ACCEPTANCE,
                   covariance: bool = False, budget: int | None = None, warmup_budget: int | None = None,
                   progress: bool = False, return_warmup: bool = False, **hyper: Any):
    """Warm up ``kernel`` (``"pm"`` or ``"mcwm"``: the random walk; ``adapt_scale``, key
    ``fold_in(rng_key, 0)``), then run the frozen kernel from the warmed-up chains (key
    ``fold_in(rng_key, 1)``): ``num_steps`` MH steps, or until ``budget`` env steps in all
    (warmup's included) are spent. ``metadata["warmup"]`` records the frozen scale, the
    chains' final scales and acceptances; ``metadata["adaptation_env_steps"]`` warmup's cost.
    ``return_warmup``: also return the ``Warmup`` (its segments' positions, for instance)."""
    if kernel not in RANDOM_WALK:
        raise ValueError(f"warmup adapts the random walk's scale: kernel must be 'pm' or 'mcwm', got {kernel!r}")
    if (num_steps is None) == (budget is None):
        raise ValueError("give num_steps (MH steps after warmup) or budget (env steps in all), not both")
    base = model.algorithm(kernel, **hyper)
    sigma0 = base.hyperparameters["sigma"]
    k_pos, k_warm, k_run = jax.random.split(as_key(rng_key), 3)
    positions = jax.vmap(model.policy.init)(jax.random.split(k_pos, num_chains))
    w = adapt_scale(lambda s: model.algorithm(kernel, **{**hyper, "sigma": s}), k_warm, num_chains=num_chains,
                    num_steps=warmup_steps, initial_positions=positions, sigma=sigma0,
                    target_acceptance=target_acceptance, covariance=covariance, budget=warmup_budget)
    algo = model.algorithm(kernel, **{**hyper, "sigma": w.sigma})
    if budget is not None:
        res = sample_budget(algo, k_run, num_chains=num_chains, budget=max(budget - w.env_steps, 1),
                            initial_state=w.state)
    else:
        res = sample(algo, k_run, num_chains=num_chains, num_steps=num_steps, progress=progress,
                     initial_state=w.state)
    info = {"num_steps": w.num_steps, "target_acceptance": float(target_acceptance), "covariance": bool(covariance),
            "sigma": float(np.exp(w.log_scale.mean()) * sigma0), "log_scale": w.log_scale.tolist(),
            "acceptance": w.acceptance.tolist(), "env_steps": w.env_steps}
    res = res._replace(metadata={**res.metadata, "warmup": info, "adaptation_env_steps": int(w.env_steps)})
    return (res, w) if return_warmup else res
