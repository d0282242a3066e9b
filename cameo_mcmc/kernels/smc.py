"""Adaptive tempered sequential Monte Carlo for noisy targets (docs/design.md, "A population
that anneals").

A population of M particles (theta, u), u the estimator's auxiliary variables: the standard
normals that drive the N episodes' actions (and the episodes' other randomness, drawn fresh
from a key at each evaluation). Level lambda in [0, 1] targets, on the extended space,

    pi_lambda(theta, u) ∝ q0(theta)^(1 - lambda) * (p(theta) * U_hat(theta, u))^lambda * q(u),

q0 the initial distribution (normalised; the prior itself where the prior is proper and chosen),
p the prior, U_hat = exp(l(theta, u)) the unbiased estimate of the utility at the target's
temperature (``UtilityEstimator``). Every level is an exact target on the extended space and
lambda = 1 is the pseudo-marginal target p(theta) q(u) U_hat(theta, u), whose theta-marginal is
p(theta) E[U_hat]. The incremental weight of a step lambda -> lambda + delta is
delta * (log p + l - log q0), computed from the stored episodes' values: no new episode. The
next lambda keeps ``target_ess`` of the weights' ESS (BlackJAX's ``ess_solver`` with its
``dichotomy``); BlackJAX's systematic resampling is the selection; ``num_moves``
pseudo-marginal MH moves at the new level are the mutation: theta' = theta + s L eps (L the
Cholesky factor of the particles' covariance, s adapted between levels on the acceptance:
adaptive SMC), u' = rho u + sqrt(1 - rho^2) eps' (Crank-Nicolson, leaves q invariant), the
proposal's episodes run on u' with fresh keys; the acceptance is the shared MH test
(``kernels.acceptance``).

For ``utility="exp-mean"`` l = mean_i G_i / T, so lambda is a temperature: level lambda is the
exp-mean target at T / lambda. For the paper's mean-exp utility the levels are powers
U_hat^lambda of one estimate (each exact on the extended space, with theta-marginal
q0^(1-lambda) p^lambda E[U_hat^lambda]); only lambda = 1 is the named target.

The number of episodes may grow along the levels (``extend``): a particle's u gains k more
episodes drawn from q, weighted by U_hat_{N+k}^lambda / U_hat_N^lambda (an SMC step between
two extended targets at one lambda), so the log-estimate's noise at the level can stay near
the range where pseudo-marginal moves still accept. With ``exp-mean`` the target depends on N
(``episodes.estimators``): the run ends at the N it is given.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
from blackjax.smc import resampling
from blackjax.smc.ess import ess as blackjax_ess
from blackjax.smc.ess import log_ess as blackjax_log_ess
from blackjax.smc.ess import ess_solver
from blackjax.smc.solver import dichotomy

from ..envs.base import Array
from .smc_moves import _FIELDS, estimator_refresh, mutate, proposal_factor
from .smc_state import Exploration, NoisyEstimator, SMCInfo, SMCState, _draw, _evaluate, level_log_density

__all__ = ["Exploration", "NoisyEstimator", "SMCInfo", "SMCState", "build_kernel", "extend", "init", "jackknife_sd",
           "estimator_refresh", "level_log_density", "mutate", "proposal_factor"]

SCALE_UP, SCALE_DOWN = 1.3, 0.7  # the random walk's scale between levels, on the level's acceptance
ACCEPT_HIGH, ACCEPT_LOW = 0.35, 0.15
GRID = 96  # the exploring levels' candidate steps of lambda (geometric, 1e-6 to the room left)


def init(positions: Array, rng_key: Array, estimator: NoisyEstimator, log_prior_fn: Callable,
         log_initial_fn: Callable, num_episodes: int, scale: float,
         exploration: Exploration | None = None) -> tuple[SMCState, Array]:
    """Level 0: the particles (draws of q0) with fresh u ~ q and their episodes.

    Parameters
    ----------
    positions : Array
        ``[M, D]`` draws of q0.
    rng_key : Array
        The noise's and the episodes' key.
    estimator : NoisyEstimator
    log_prior_fn, log_initial_fn : callable
        log p(theta) and log q0(theta).
    num_episodes : int
        n, the pieces of each particle's first estimate.
    scale : float
        s, the random walk's first factor.
    exploration : Exploration, optional
        The shared novelty of the early levels (its state starts from ``init``).

    Returns
    -------
    tuple
        ``(SMCState, env_steps)``.
    """
    k_noise, k_values, k_novelty = jax.random.split(rng_key, 3)
    m = positions.shape[0]
    noise = _draw(estimator, k_noise, m, num_episodes)
    values, extras, steps = _evaluate(estimator, k_values, positions, noise)
    state = SMCState(positions, noise, values, extras, jax.vmap(estimator.log_estimate)(values),
                     jax.vmap(log_prior_fn)(positions), jax.vmap(log_initial_fn)(positions),
                     jnp.float32(0.0), jnp.float32(0.0), jnp.float32(scale),
                     None if exploration is None else (exploration.init(k_novelty), jnp.float32(0.0)))
    return state, steps


def _bridge(state: SMCState) -> Array:
    """log p + l - log q0 per particle: delta times it is a step's incremental log-weight."""
    g = state.log_prior + state.log_estimate - state.log_initial
    return jnp.where(jnp.isnan(g), -jnp.inf, g)


def _weigh(log_weights: Array) -> tuple[Array, Array, Array]:
    """(normalised weights, log of the mean weight, ESS over M) of incremental log-weights (NaN: 0)."""
    m = log_weights.shape[0]
    log_weights = jnp.where(jnp.isnan(log_weights), -jnp.inf, log_weights)
    return (jax.nn.softmax(log_weights), jax.nn.logsumexp(log_weights) - jnp.log(jnp.float32(m)),
            blackjax_ess(log_weights) / m)


def _take(state: SMCState, ancestors: Array, increment: Array) -> SMCState:
    """The particles ``ancestors`` (their points, noise and episodes), the population's fields kept,
    ``increment`` added to the log-evidence."""
    shared = dict(tempering=state.tempering, log_evidence=state.log_evidence + increment, scale=state.scale,
                  novelty=state.novelty)
    taken = jax.tree.map(lambda x: x[ancestors], state._replace(**{k: None for k in shared}))
    return taken._replace(**shared)


def _select(rng_key: Array, state: SMCState, log_weights: Array, resample: Callable):
    """Resample by the weights; the log mean weight and the ESS share before it."""
    weights, increment, ess = _weigh(log_weights)
    ancestors = resample(rng_key, weights, log_weights.shape[0])
    return _take(state, ancestors, increment), increment, ess, ancestors


def _adapt_scale(scale: Array, acceptance: Array) -> Array:
    return scale * jnp.where(acceptance > ACCEPT_HIGH, SCALE_UP, jnp.where(acceptance < ACCEPT_LOW, SCALE_DOWN, 1.0))


def build_kernel(estimator: NoisyEstimator, log_prior_fn: Callable, log_initial_fn: Callable, *,
                 target_ess: float, num_moves: int, correlation: float,
                 resample: Callable = resampling.systematic, waste_free: int | None = None,
                 split: bool = False, exploration: Exploration | None = None) -> Callable:
    """One level: the next lambda, the selection and the mutation.

    Parameters
    ----------
    estimator : NoisyEstimator
    log_prior_fn, log_initial_fn : callable
        log p and log q0.
    target_ess : float
        The share of the ESS in (0, 1) the incremental weights keep.
    num_moves : int
        MH moves after the selection.
    correlation : float
        rho of the Crank-Nicolson step of u.
    resample : callable
        BlackJAX's ``resampling.systematic`` or another of its schemes.
    waste_free : int, optional
        P: waste-free SMC (Dau & Chopin 2022): M / P ancestors are resampled and each runs a
        chain of P - 1 moves; all P states of every chain are the next particles (``num_moves``
        is then unused). None: every particle resampled and moved ``num_moves`` times.
    split : bool
        ``mutate``'s: theta with u fixed, then u with theta fixed, in every move.
    exploration : Exploration, optional
        A shared novelty in the early levels: each level first updates the estimator from every
        particle's episodes, and the step's log-weight is delta * bridge + w(lambda') B'(x) -
        w(lambda) B(x) (B' under the updated estimator: no episode is run); the moves target the
        level with w(lambda') B'. Not with ``waste_free``.

    Returns
    -------
    callable
        ``kernel(rng_key, state, max_tempering=1.0) -> (state, SMCInfo)``; ``max_tempering``
        caps lambda (a level that stops short of the target, e.g. to grow N first). With
        lambda already at the cap the step only moves (delta = 0, uniform weights, no
        resampling).
    """

    cfg = _Levels(estimator, log_prior_fn, log_initial_fn, target_ess, num_moves, correlation, resample,
                  waste_free, split, exploration)

    def kernel(rng_key: Array, state: SMCState, max_tempering: Array = 1.0):
        return _level(cfg, rng_key, state, max_tempering)

    return kernel


class _Levels(NamedTuple):
    """``build_kernel``'s settings, read by the level functions below."""

    estimator: NoisyEstimator
    log_prior_fn: Callable
    log_initial_fn: Callable
    target_ess: float
    num_moves: int
    correlation: float
    resample: Callable
    waste_free: int | None
    split: bool
    exploration: Exploration | None


def _level(cfg: _Levels, rng_key: Array, state: SMCState, max_tempering: Array):
    k_select, k_move, k_novelty = jax.random.split(rng_key, 3)
    bridge = _bridge(state)
    room = jnp.maximum(jnp.float32(max_tempering) - state.tempering, 0.0)
    if cfg.exploration is not None:
        return _exploring_level(cfg, k_select, k_move, k_novelty, state, bridge, room)
    delta = ess_solver(lambda g: g, bridge, cfg.target_ess, room, dichotomy)
    delta = jnp.clip(jnp.nan_to_num(delta, nan=0.0), 0.0, room)
    delta = jnp.where(state.tempering + delta > 1.0 - 1e-6, 1.0 - state.tempering, delta)
    if cfg.waste_free is not None:
        return _waste_free_level(cfg, k_select, k_move, state, delta, bridge)

    def select(s):
        return _select(k_select, s, jnp.where(delta > 0, delta * bridge, 0.0), cfg.resample)

    def keep(s):
        return s, jnp.float32(0.0), jnp.float32(1.0), jnp.arange(bridge.shape[0])

    state, increment, ess, ancestors = jax.lax.cond(delta > 0, select, keep, state)
    state = state._replace(tempering=jnp.minimum(state.tempering + delta, 1.0))
    return _moved(cfg, k_move, state, ess, increment, ancestors)


def _moved(cfg: _Levels, k_move, state, ess, increment, ancestors, bonus=None):
    scale = state.scale
    state, (acc, per_particle, nonfinite, steps) = mutate(
        k_move, state, cfg.num_moves, cfg.estimator, cfg.log_prior_fn, cfg.log_initial_fn, cfg.correlation,
        split=cfg.split, bonus=bonus)
    state = state._replace(scale=_adapt_scale(state.scale, acc))
    return state, SMCInfo(state.tempering, ess, increment, acc, per_particle, nonfinite, steps, ancestors, scale)


def _exploring_level(cfg: _Levels, k_select, k_move, k_novelty, state, bridge, room):
    exploration = cfg.exploration
    held, w_now = state.novelty  # the particles target the level with w_now B(held)
    b_now = jax.vmap(exploration.bonus, in_axes=(None, 0))(held, state.extras)
    novelty = jax.lax.cond(exploration.weight(state.tempering) > 0,
                           lambda: exploration.update(held, k_novelty, state.extras), lambda: held)
    b_new = jax.vmap(exploration.bonus, in_axes=(None, 0))(novelty, state.extras)
    lam = state.tempering

    def log_weights(delta):
        lw = delta * bridge + exploration.weight(lam + delta) * b_new - w_now * b_now
        return jnp.where(jnp.isnan(lw), -jnp.inf, lw)

    # the ESS need not fall with delta here (the bonus's weight falls as lambda grows): the
    # largest delta of a geometric grid that keeps the target ESS, else the grid's best ESS
    m = bridge.shape[0]
    room = jnp.where(exploration.weight(lam) > 0, jnp.minimum(room, exploration.max_step), room)
    grid = jnp.concatenate([jnp.zeros(1), room * jnp.geomspace(1e-6, 1.0, GRID)])
    log_ess = jax.vmap(lambda d: blackjax_log_ess(jnp.nan_to_num(log_weights(d))))(grid)
    ok = log_ess >= jnp.log(m * cfg.target_ess)
    delta = jnp.where(jnp.any(ok), jnp.max(jnp.where(ok, grid, 0.0)), grid[jnp.argmax(log_ess)])
    delta = jnp.where(lam + delta > 1.0 - 1e-6, 1.0 - lam, delta)
    lam_new = jnp.minimum(lam + delta, 1.0)
    w = exploration.weight(lam_new)
    state, increment, ess, ancestors = _select(k_select, state._replace(novelty=(novelty, w)),
                                               log_weights(delta), cfg.resample)
    state = state._replace(tempering=lam_new)
    bonus = lambda extras: w * jax.vmap(exploration.bonus, in_axes=(None, 0))(novelty, extras)  # noqa: E731
    return _moved(cfg, k_move, state, ess, increment, ancestors, bonus)


def _waste_free_level(cfg: _Levels, k_select, k_move, state, delta, bridge):
    m, p = bridge.shape[0], cfg.waste_free
    weights, increment, ess = _weigh(jnp.where(delta > 0, delta * bridge, 0.0))
    chol = proposal_factor(state.position, state.scale, weights)
    ancestors = cfg.resample(k_select, weights, m // p)
    lam = jnp.minimum(state.tempering + delta, 1.0)
    start = _take(state, ancestors, increment)._replace(tempering=lam)
    path, (acc, per_chain, nonfinite, steps) = mutate(
        k_move, start, p - 1, cfg.estimator, cfg.log_prior_fn, cfg.log_initial_fn, cfg.correlation, chol, True,
        cfg.split)
    moved = {f: jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]).reshape((m,) + a.shape[1:]),
                             getattr(start, f), getattr(path, f)) for f in _FIELDS}
    new = start._replace(**moved, scale=_adapt_scale(state.scale, acc))
    return new, SMCInfo(lam, ess, increment, acc, jnp.tile(per_chain, p), nonfinite, steps,
                        jnp.tile(ancestors, p), state.scale)


def extend(rng_key: Array, state: SMCState, num_new: int, estimator: NoisyEstimator,
           resample: Callable = resampling.systematic) -> tuple[SMCState, SMCInfo]:
    """``num_new`` more pieces (episodes) per particle at the state's level (module docstring).

    The new pieces' u are drawn from q; the weight is lambda (l_{N+k} - l_N); the population
    is resampled by it. No move: the level's kernel follows.

    Parameters
    ----------
    rng_key : Array
    state : SMCState
    num_new : int
        k, the pieces added to each particle.
    estimator : NoisyEstimator
    resample : callable

    Returns
    -------
    tuple
        ``(SMCState, SMCInfo)`` with N + k pieces a particle.
    """
    k_noise, k_values, k_select = jax.random.split(rng_key, 3)
    m = state.position.shape[0]
    noise_new = _draw(estimator, k_noise, m, num_new)
    values_new, extras_new, steps = _evaluate(estimator, k_values, state.position, noise_new)
    values = jnp.concatenate([state.values, values_new], axis=1)
    extras = jax.tree.map(lambda a, b: jnp.concatenate([a, b], axis=1), state.extras, extras_new)
    log_estimate = jax.vmap(estimator.log_estimate)(values)
    lam = state.tempering
    log_weights = jnp.where(lam > 0, lam * (log_estimate - state.log_estimate), 0.0)
    grown = state._replace(noise=jnp.concatenate([state.noise, noise_new], axis=1), values=values,
                           extras=extras, log_estimate=log_estimate)
    grown, increment, ess, ancestors = _select(k_select, grown, log_weights, resample)
    zero = jnp.float32(0.0)
    return grown, SMCInfo(grown.tempering, ess, increment, zero, jnp.zeros(m), jnp.int32(0), steps, ancestors,
                          state.scale)


def jackknife_sd(log_estimate: Callable, values: Array) -> Array:
    """The jackknife's sd of the log-estimate of one particle's ``values [n]`` (n >= 2): the
    noise of l at that particle, from its own pieces (what N's growth reads).

    Parameters
    ----------
    log_estimate : callable
        ``values [m] -> l``.
    values : Array
        ``[n]``.

    Returns
    -------
    Array
        The sd (inf for n < 2).
    """
    n = values.shape[-1]
    if n < 2:
        return jnp.float32(jnp.inf)
    drop = jnp.array([[j for j in range(n) if j != i] for i in range(n)])
    loo = jax.vmap(log_estimate)(values[drop])
    return jnp.sqrt((n - 1) / n * jnp.sum((loo - loo.mean()) ** 2))


def initial_scale(num_params: int) -> float:
    """2.38 / sqrt(d): the random walk's optimal scale on a Gaussian (Roberts et al. 1997)."""
    return 2.38 / math.sqrt(num_params)
