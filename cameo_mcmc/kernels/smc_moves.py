"""The tempered SMC kernel's mutation (``kernels.smc``): pseudo-marginal MH moves of every
particle at its level, theta by a random walk scaled by the particles' covariance, u by
Crank-Nicolson (or the estimator's own q-reversible refresh)."""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

from ..envs.base import Array
from .acceptance import metropolis_hastings
from .smc_state import JITTER, NoisyEstimator, SMCState, _evaluate, level_log_density

__all__ = ["estimator_refresh", "mutate", "proposal_factor"]


def proposal_factor(position: Array, scale: Array, weights: Array | None = None) -> Array:
    """s L: L the Cholesky factor of the particles' (weighted) covariance, s the scale; s I where
    it is not finite.

    Parameters
    ----------
    position : Array
        ``[M, D]``.
    scale : Array
        s.
    weights : Array, optional
        ``[M]`` normalised weights (default: equal).

    Returns
    -------
    Array
        ``[D, D]``.
    """
    m, d = position.shape
    w = jnp.full(m, 1.0 / m) if weights is None else weights
    centred = position - w @ position
    cov = (centred * w[:, None]).T @ centred / jnp.maximum(1.0 - jnp.sum(w ** 2), 1e-12)
    chol = jnp.linalg.cholesky(cov + JITTER * jnp.eye(d)) * scale
    return jnp.where(jnp.all(jnp.isfinite(chol)), chol, scale * jnp.eye(d))


def mutate(rng_key: Array, state: SMCState, num_moves: int, estimator: NoisyEstimator, log_prior_fn: Callable,
           log_initial_fn: Callable, correlation: float, chol: Array | None = None,
           keep_path: bool = False, split: bool = False,
           bonus: Callable | None = None) -> tuple[SMCState, tuple]:
    """``num_moves`` pseudo-marginal MH moves of every particle at the state's level.

    theta' = theta + s L eps with L the Cholesky factor of the particles' covariance (fixed over
    the moves), u' = rho u + sqrt(1 - rho^2) eps'; the episodes of theta' run on u' with fresh
    keys. The current point keeps its stored estimate (exact pseudo-marginal).

    Parameters
    ----------
    rng_key : Array
    state : SMCState
        The population at its level (``state.tempering``).
    num_moves : int
    estimator : NoisyEstimator
    log_prior_fn, log_initial_fn : callable
        log p and log q0.
    correlation : float
        rho of the Crank-Nicolson step of u.
    chol : Array, optional
        s L (default: ``proposal_factor`` of the state's particles).
    keep_path : bool
        Return every move's states (waste-free SMC) instead of the last.
    split : bool
        Each move is two MH tests: theta' with u fixed (the estimates of theta and theta' share
        all their random numbers), then u' (``estimator_refresh``) with theta fixed; each leaves
        the level invariant. False: (theta', u') proposed together.
    bonus : callable, optional
        ``bonus(extras [M, n, ...]) -> [M]``: w B of the level (``Exploration``), added to each
        point's log-density (the current points' under the same estimator).

    Returns
    -------
    tuple
        ``(state, (mean acceptance, per-particle accepted share, nonfinite count, env steps))``;
        with ``keep_path`` the state's leaves are ``[num_moves, M, ...]``.
    """
    chol = proposal_factor(state.position, state.scale) if chol is None else chol
    test = _MHTest(estimator, log_prior_fn, log_initial_fn, state.tempering, bonus)

    def one(s, key):
        k_theta, k_noise, k_joint, k_split = jax.random.split(key, 4)
        position = s.position + jax.random.normal(k_theta, s.position.shape) @ chol.T
        if not split:  # theta and u together
            noise = estimator_refresh(estimator, k_noise, s.noise, correlation)
            s, p_accept, accepted, nonfinite, steps = test(s, k_joint, position, noise)
        else:  # theta with u fixed (common random numbers), then u with theta fixed
            s, p_accept, accepted, nonfinite, steps = test(s, k_joint, position, s.noise)
            noise = estimator_refresh(estimator, k_noise, s.noise, correlation)
            s, _, _, nonfinite_u, steps_u = test(s, k_split, s.position, noise)
            nonfinite, steps = nonfinite | nonfinite_u, steps + steps_u
        return s, (s if keep_path else None, p_accept, accepted, nonfinite, steps)

    state, (path, p_accept, accepted, nonfinite, steps) = jax.lax.scan(one, state,
                                                                       jax.random.split(rng_key, num_moves))
    return (path if keep_path else state), (jnp.mean(p_accept), jnp.mean(accepted.astype(jnp.float32), axis=0),
                                            jnp.sum(nonfinite).astype(jnp.int32), jnp.sum(steps).astype(jnp.int32))


_FIELDS = ("position", "noise", "values", "extras", "log_estimate", "log_prior", "log_initial")


class _MHTest(NamedTuple):
    """One MH test of proposed (position, noise) against the particles' points at level lambda."""

    estimator: NoisyEstimator
    log_prior_fn: Callable
    log_initial_fn: Callable
    tempering: Array
    bonus: Callable | None

    def __call__(self, s: SMCState, key: Array, position: Array, noise: Array):
        k_values, k_accept = jax.random.split(key)
        lam = self.tempering
        values, extras, steps = _evaluate(self.estimator, k_values, position, noise)
        log_estimate = jax.vmap(self.estimator.log_estimate)(values)
        log_prior = jax.vmap(self.log_prior_fn)(position)
        log_initial = jax.vmap(self.log_initial_fn)(position)
        new = dict(position=position, noise=noise, values=values, extras=extras, log_estimate=log_estimate,
                   log_prior=log_prior, log_initial=log_initial)
        cur = {f: getattr(s, f) for f in _FIELDS}
        # the level's density: lambda l (and w B) the estimate's part, the rest the prior's (at
        # lambda = 0 the estimate does not enter the level, but a non-finite one is still refused)
        extra_new, extra_cur = (0.0, 0.0) if self.bonus is None else (self.bonus(extras), self.bonus(s.extras))
        kept, accepted, p_accept, nonfinite = jax.vmap(metropolis_hastings)(
            jax.random.split(k_accept, s.position.shape[0]), lam * log_estimate + extra_new,
            level_log_density(lam, 0.0, log_prior, log_initial),
            lam * s.log_estimate + extra_cur, level_log_density(lam, 0.0, s.log_prior, s.log_initial), cur, new)
        return s._replace(**kept), p_accept, accepted, nonfinite, steps


def estimator_refresh(estimator: NoisyEstimator, rng_key: Array, noise: Array, correlation: float) -> Array:
    """A q-reversible proposal of the particles' u ``[M, n, W]``: the estimator's own
    (``NoisyEstimator.refresh``) or Crank-Nicolson, u' = rho u + sqrt(1 - rho^2) eps.

    Parameters
    ----------
    estimator : NoisyEstimator
    rng_key : Array
    noise : Array
        ``[M, n, W]``.
    correlation : float
        rho.

    Returns
    -------
    Array
        u', the shape of ``noise``.
    """
    if estimator.refresh is not None:
        return jax.vmap(estimator.refresh, in_axes=(0, 0, None))(
            jax.random.split(rng_key, noise.shape[0]), noise, correlation)
    rho = jnp.float32(correlation)
    return rho * noise + jnp.sqrt(1.0 - rho ** 2) * jax.random.normal(rng_key, noise.shape)
