"""The tempered SMC kernel's data (``kernels.smc``): its noisy estimator's interface, the
population's state, the exploring levels' bonus, a level's info, and the level's density."""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp

from ..envs.base import Array

__all__ = ["Exploration", "NoisyEstimator", "SMCInfo", "SMCState", "level_log_density"]


JITTER = 1e-8  # added to the particles' covariance's diagonal


class NoisyEstimator(NamedTuple):
    """An unbiased estimator of a likelihood from N independent pieces (episodes).

    Attributes
    ----------
    values : callable
        ``values(rng_key, position, noise [n, W]) -> (values [n], extras)``: one value per piece
        (an episode's discounted return) and per-piece pytree ``extras`` (leaves ``[n]``);
        ``noise`` is the pieces' standard normals (u), the key their other randomness.
    log_estimate : callable
        ``log_estimate(values [n]) -> l``: the log of the unbiased estimate from n pieces.
    noise_width : int
        W, the standard normals per piece (0: none).
    env_steps : callable
        ``env_steps(extras) -> int32``: the work of a batch of pieces (``extras`` leaves
        ``[M, n]``; 0 for a generic estimator).
    draw : callable, optional
        ``draw(rng_key, n) -> u [n, W]`` from q (default: standard normals).
    refresh : callable, optional
        ``refresh(rng_key, u [n, W], rho) -> u'``, a proposal that leaves q invariant and is
        q-reversible (default: Crank-Nicolson with rho).
    """

    values: Callable
    log_estimate: Callable
    noise_width: int
    env_steps: Callable = lambda extras: jnp.int32(0)
    draw: Callable | None = None
    refresh: Callable | None = None


class SMCState(NamedTuple):
    """A population at one level.

    Attributes
    ----------
    position : Array
        ``[M, D]`` the particles' theta.
    noise : Array
        ``[M, N, W]`` their auxiliary normals u.
    values : Array
        ``[M, N]`` the pieces' values (discounted returns) the estimates combine.
    extras : pytree
        Leaves ``[M, N]``: per-episode undiscounted returns and lengths.
    log_estimate : Array
        ``[M]`` l(theta, u), the log-estimate at the target's temperature.
    log_prior : Array
        ``[M]`` log p(theta).
    log_initial : Array
        ``[M]`` log q0(theta).
    tempering : Array
        lambda.
    log_evidence : Array
        log Z_hat_lambda: the running sum of the levels' log mean incremental weights.
    scale : Array
        s, the random walk's factor on the particles' Cholesky factor.
    novelty : pytree
        ``(estimator state, w)``: the shared novelty estimator's state (``Exploration``) and the
        bonus's weight in the level the particles target (0 at q0); None without one.
    """

    position: Array
    noise: Array
    values: Array
    extras: Any
    log_estimate: Array
    log_prior: Array
    log_initial: Array
    tempering: Array
    log_evidence: Array
    scale: Array
    novelty: Any = None


class Exploration(NamedTuple):
    """A novelty bonus shared by the population in the early levels: level lambda's target is
    multiplied by exp(w(lambda) B(x)), B the bonus of a particle's episodes under the estimator
    of that level, w(lambda) = 0 from some lambda on (the target's levels are then exact).

    Attributes
    ----------
    init : callable
        ``init(rng_key) -> novelty state``.
    bonus : callable
        ``bonus(state, extras) -> B``: one particle's (its episodes' ``extras``, leaves ``[n, ...]``).
    update : callable
        ``update(state, rng_key, extras) -> state`` from every particle's (leaves ``[M, n, ...]``).
    weight : callable
        ``weight(lambda) -> w >= 0``.
    max_step : float
        The largest step of lambda a level takes while w > 0 (the exploration's levels; the
        weights' ESS alone would let a plateau of equal returns skip them in one step).
    """

    init: Callable
    bonus: Callable
    update: Callable
    weight: Callable
    max_step: float = 1.0


class SMCInfo(NamedTuple):
    """One level (or one extension of the episodes at a level).

    Attributes
    ----------
    tempering : Array
        lambda after the step.
    ess : Array
        The incremental weights' ESS over M, before resampling.
    log_evidence_increment : Array
        log of their mean.
    move_acceptance : Array
        Mean MH acceptance probability over the moves and particles.
    particle_acceptance : Array
        ``[M]`` each particle's accepted share of the moves.
    nonfinite_proposals : Array
        Proposals rejected for a non-finite estimate or prior, over the moves.
    level_env_steps : Array
        int32: env steps of the step (moves and new episodes).
    ancestors : Array
        ``[M]`` the resampled indices.
    scale : Array
        The random walk's scale the moves used.
    """

    tempering: Array
    ess: Array
    log_evidence_increment: Array
    move_acceptance: Array
    particle_acceptance: Array
    nonfinite_proposals: Array
    level_env_steps: Array
    ancestors: Array
    scale: Array


def _evaluate(estimator: NoisyEstimator, rng_key: Array, positions: Array, noise: Array):
    keys = jax.random.split(rng_key, positions.shape[0])
    values, extras = jax.vmap(estimator.values)(keys, positions, noise)
    steps = jnp.asarray(estimator.env_steps(extras), jnp.int32)
    return values, extras, steps


def _draw(estimator: NoisyEstimator, rng_key: Array, m: int, n: int) -> Array:
    if estimator.draw is None:
        return jax.random.normal(rng_key, (m, n, estimator.noise_width))
    return jax.vmap(lambda k: estimator.draw(k, n))(jax.random.split(rng_key, m))


def level_log_density(tempering: Array, log_estimate: Array, log_prior: Array, log_initial: Array) -> Array:
    """log pi_lambda(theta, u) - log q(u), up to a constant (module docstring).

    Parameters
    ----------
    tempering : Array
        lambda.
    log_estimate, log_prior, log_initial : Array
        l, log p and log q0 at the particles.

    Returns
    -------
    Array
        (1 - lambda) log q0 + lambda (log p + l).
    """
    return (1.0 - tempering) * log_initial + tempering * (log_prior + log_estimate)
