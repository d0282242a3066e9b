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
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
from blackjax.smc import resampling
from blackjax.smc.ess import ess as blackjax_ess
from blackjax.smc.ess import log_ess as blackjax_log_ess
from blackjax.smc.ess import ess_solver
from blackjax.smc.solver import dichotomy

from ..envs.base import Array
from .acceptance import metropolis_hastings

__all__ = ["Exploration", "NoisyEstimator", "SMCInfo", "SMCState", "build_kernel", "extend", "init", "jackknife_sd",
           "estimator_refresh", "level_log_density", "mutate", "proposal_factor"]

SCALE_UP, SCALE_DOWN = 1.3, 0.7  # the random walk's scale between levels, on the level's acceptance
ACCEPT_HIGH, ACCEPT_LOW = 0.35, 0.15
JITTER = 1e-8  # added to the particles' covariance's diagonal
GRID = 96  # the exploring levels' candidate steps of lambda (geometric, 1e-6 to the room left)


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
