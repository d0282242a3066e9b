"""The replicas parallel tempering moves between temperatures (``parallel_tempering``): what a
kernel is at inverse temperature beta, for the exact pseudo-marginal / MCwM chains and for the
paper's CAMEO. Level beta targets p(theta) q(theta)^((1 - beta)^a) E[exp(beta G / T)]
(``_level_prior`` is the prior and reference part; ``parallel_tempering``'s docstring has the
extended targets and why a swap is exact)."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, NamedTuple

import jax.numpy as jnp

from ..envs.base import Array
from ..episodes.estimators import log_mean_exp
from .cameo import build_kernel as _cameo_kernel
from .cameo import init as _cameo_init
from .cameo_step import score as _cameo_score
from .pseudo_marginal import build_kernel as _pm_kernel
from .pseudo_marginal import check_sigma, estimate_env_steps
from .pseudo_marginal import init as _pm_init

__all__ = ["Replica", "cameo_replica", "pseudo_marginal_replica"]


def _tempered_log_mean_exp(terms: Array, beta: Array | float) -> Array:
    """log((1/N) sum_i exp(beta ell_i)) over the last axis."""
    return log_mean_exp(beta * terms)


class Replica(NamedTuple):
    """What the tempering wrapper needs of a kernel, at inverse temperature ``beta``.

    Attributes
    ----------
    init : callable
        ``init(position, key, beta) -> state``.
    step : callable
        ``step(key, state, beta, scale) -> (state, info)``; ``scale`` multiplies the kernel's
        proposal sd (the level's, from ``TemperingState.scales``).
    log_density : callable
        ``log_density(moving, resident, beta)``: the log extended target at a level of the
        replica ``moving`` if it came to the level whose present state is ``resident`` (whose
        level-bound parts, e.g. Phi, it would use).
    settle : callable
        ``settle(moving, resident, beta)``: the state that level holds after the swap.
    mean_return : callable
        ``mean_return(state)``: the undiscounted mean return of the state's stored episodes
        (NaN when there are none), for the diagnostics.
    """

    init: Callable
    step: Callable
    log_density: Callable
    settle: Callable
    mean_return: Callable


# --- the pseudo-marginal / MCwM replica ------------------------------------------------------


def _level_prior(logprior_fn, reference_fn, reference_power: float = 1.0):
    """log p(x) + (1 - beta)^a log q(x): a = 1 is the linear path of Syed et al.; a > 1 lets
    the reference fade faster towards beta = 1 (every level is still a proper target and the
    beta = 1 level is the target itself, so exactness is unchanged)."""
    def at(beta):
        def log_p(x):
            lp = jnp.asarray(logprior_fn(x) if logprior_fn is not None else 0.0, jnp.float32)
            if reference_fn is not None:
                lp = lp + (1.0 - beta) ** reference_power * reference_fn(x)
            return lp
        return log_p
    return at


def _strip(info):
    """The wrapped kernel's info with the user's aux only (and its env steps)."""
    cur, prop = info.current_aux[0], info.proposal_aux[0]
    steps = estimate_env_steps(prop) + estimate_env_steps(cur) * (info.num_estimates == 2)
    return info._replace(current_aux=cur, proposal_aux=prop, env_steps=steps)


def _tempered_estimator(log_terms_fn: Callable, has_aux: bool):
    """beta -> an estimator of log mean exp(beta ell) that keeps ell beside the user's aux."""
    def estimator(beta):
        def estimate(key, x):
            out = log_terms_fn(key, x)
            terms, aux = out if has_aux else (out, ())
            terms = jnp.asarray(terms, jnp.float32)
            return _tempered_log_mean_exp(terms, beta), (aux, terms)
        return estimate
    return estimator


def _pm_mean_return(state):
    aux = state.aux[0]
    return aux.mean_return if hasattr(aux, "mean_return") else jnp.float32(jnp.nan)


def pseudo_marginal_replica(
    log_terms_fn: Callable,
    sigma: Any,
    *,
    refresh_current: bool = False,
    logprior_fn: Callable | None = None,
    reference_fn: Callable | None = None,
    has_aux: bool = False,
    reference_power: float = 1.0,
) -> Replica:
    """The exact pseudo-marginal (or MCwM) kernel at inverse temperature beta.

    Parameters
    ----------
    log_terms_fn : callable
        ``(key, x) -> ell [N]`` (or ``(ell, aux)`` with ``has_aux``): log-terms whose mean of
        exp is an unbiased likelihood estimate (ell_i = G_i / T for episodes).
    sigma : float, array or matrix
        The random walk's scale.
    refresh_current : bool
        MCwM levels.
    logprior_fn, reference_fn : callable, optional
        log p and a proper reference's log q (level beta has q^((1 - beta)^a)).
    has_aux : bool
        As above.
    reference_power : float
        a.

    Returns
    -------
    Replica
        Level beta estimates with log mean exp(beta ell) and keeps ell in the state
        (``aux = (aux, ell)``), so a swap rescores the stored terms.
    """
    sigma = check_sigma(sigma)
    kernel = _pm_kernel(bool(refresh_current), has_aux=True)
    level_prior = _level_prior(logprior_fn, reference_fn, reference_power)
    estimator = _tempered_estimator(log_terms_fn, has_aux)

    def init_fn(position, key, beta):
        return _pm_init(position, key, estimator(beta), level_prior(beta), has_aux=True)

    def step_fn(key, state, beta, scale=1.0):
        state, info = kernel(key, state, estimator(beta), level_prior(beta), sigma * scale)
        return state, _strip(info)

    def log_density(moving, resident, beta):
        return _tempered_log_mean_exp(moving.aux[1], beta) + level_prior(beta)(moving.position)

    def settle(moving, resident, beta):
        return moving._replace(log_estimate=_tempered_log_mean_exp(moving.aux[1], beta),
                               log_prior=level_prior(beta)(moving.position))

    return Replica(init_fn, step_fn, log_density, settle, _pm_mean_return)


# --- CAMEO replicas ---------------------------------------------------------------------------


def cameo_replica(config, logprior_fn: Callable, reference_fn: Callable | None = None,
                  reference_power: float = 1.0) -> Replica:
    """The paper's CAMEO at inverse temperature beta: U = exp(beta R / T).

    Phi (and the step count that freezes it) stays with the level, the replica (theta and its
    episodes) travels; the kernel keeps the accepted episodes even when it refreshes them,
    because a swap scores them.

    Parameters
    ----------
    config : CAMEOConfig
        The level kernel's configuration.
    logprior_fn : callable
        log p.
    reference_fn : callable, optional
        A proper reference's log q.
    reference_power : float
        a in q^((1 - beta)^a).

    Returns
    -------
    Replica
    """
    config = dataclasses.replace(config, store_trajectories=True)
    kernel = _cameo_kernel(config)
    level_prior = _level_prior(logprior_fn, reference_fn, reference_power)

    def init_fn(position, key, beta):
        return _cameo_init(config, position, key, level_prior(beta))

    def step_fn(key, state, beta, scale=1.0):
        return kernel(key, state, level_prior(beta), beta, scale)

    def log_density(moving, resident, beta):
        _, _, R = _cameo_score(config, resident.curiosity, moving.trajectories)
        return _tempered_log_mean_exp(R / config.temperature, beta) + level_prior(beta)(moving.position)

    def settle(moving, resident, beta):
        return moving._replace(curiosity=resident.curiosity, step=resident.step,
                               log_prior=level_prior(beta)(moving.position))

    def mean_return(state):
        return jnp.mean(state.trajectories.returns(1.0))

    return Replica(init_fn, step_fn, log_density, settle, mean_return)
