"""The paper's CAMEO step, its parts (``kernels.cameo`` assembles them): the episodes' scores
(G, L, R = mu G + lambda L), the evaluation strategies that give both points' log U_N (fresh
rollouts, or the trajectory bootstrap / TD importance-sampled from stored episodes), and Phi's
update on the accepted episodes. ``config`` is a ``cameo.CAMEOConfig``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from ..envs.base import Array
from ..episodes import bootstrap as bs
from ..episodes import curiosity as curiosity_net
from ..episodes.estimators import log_mean_exp_utility
from ..episodes.rollout import Trajectories, rollout
from ..keys import stream
from .batching import when_any

__all__ = ["EVALUATION_STRATEGIES", "Estimate", "StepEvaluation", "accepted_trajectories", "fresh_rollouts",
           "importance_sampled", "score", "train_curiosity"]


def _mean_length(traj: Trajectories) -> Array:
    return jnp.mean(traj.lengths.astype(jnp.float32))


def score(config: Any, phi: curiosity_net.CuriosityState | None, traj: Trajectories):
    """The episodes' scores, in one Phi pass over all of them.

    Parameters
    ----------
    config : CAMEOConfig
    phi : CuriosityState or None
        L's network (None: L = 0).
    traj : Trajectories
        Leading axes ``[..., E]``.

    Returns
    -------
    tuple of Array
        ``(G, L, R = mu G + lambda L)``, each ``[..., E]``.
    """
    G = traj.returns(config.gamma)
    if phi is None:
        L = jnp.zeros(G.shape)
    else:
        flat = jax.tree.map(lambda x: x.reshape(-1, *x.shape[G.ndim:]), traj)
        L = curiosity_net.errors(config.curiosity, phi, flat, config.env.action_width).reshape(G.shape)
    return G, L, config.mu * G + config.curiosity_weight * L


# --- the evaluation strategies: (theta, theta') -> both points' log U ------------------------


class Estimate(NamedTuple):
    """One point's log U and the episodes' means it reports.

    Attributes
    ----------
    log_utility : Array
        log U = logsumexp(R / T) - log N.
    mean_return, curiosity_error, mean_length : Array
        As ``EpisodeMeans``.
    """

    log_utility: Array
    mean_return: Array
    curiosity_error: Array
    mean_length: Array


class StepEvaluation(NamedTuple):
    """What an evaluation strategy returns for one MH step.

    Attributes
    ----------
    current, proposal : Estimate
        Both points' log U and means.
    current_trajectories : Trajectories
        theta's episodes (fresh or stored).
    proposal_trajectories : Trajectories
        theta''s own, or theta's under IS without fallback.
    scored_errors : Array
        The L of the episodes scored (fed to Phi's error scale).
    curiosity_reset : Array
        A blown-up L: scored on G alone, Phi to be reset.
    bootstrap_ess, used_fallback : Array
        The IS weights' ESS and whether the proposal got fresh episodes.
    env_steps : Array
        Env steps simulated.
    """

    current: Estimate
    proposal: Estimate
    current_trajectories: Trajectories
    proposal_trajectories: Trajectories
    scored_errors: Array
    curiosity_reset: Array
    bootstrap_ess: Array
    used_fallback: Array
    env_steps: Array


def _blown_up(config: Any, L: Array, where: Array | bool = True) -> Array:
    """Phi diverged: L not finite or beyond ``max_error`` (``where``: only where it counts)."""
    if config.curiosity is None:
        return jnp.bool_(False)
    return where & ~jnp.all(jnp.isfinite(L) & (jnp.abs(L) <= config.curiosity.max_error))


def _estimate(config, G, L, R, traj, temperature, reset) -> Estimate:
    """log U = logsumexp(R / T) - log N, scored on G alone if Phi blew up this step."""
    L, R = jnp.where(reset, 0.0, L), jnp.where(reset, config.mu * G, R)
    return Estimate(log_mean_exp_utility(R, temperature), jnp.mean(traj.returns(1.0)),
                    jnp.mean(L), _mean_length(traj))


def fresh_rollouts(config: Any, keys, theta, new_theta, stored, phi, temperature) -> StepEvaluation:
    """Algorithm 2 as written: N fresh episodes of theta' and (refreshing) of theta, simulated
    in one batched rollout and scored by the same Phi in one pass over the 2N episodes.

    Parameters
    ----------
    config, keys, theta, new_theta, stored, phi, temperature
        The strategies' signature: ``CAMEOConfig``, (estimate, refresh) keys, both points,
        the stored episodes or None, Phi, T / beta.

    Returns
    -------
    StepEvaluation
    """
    env, policy, N = config.env, config.policy, config.num_episodes
    key_estimate, key_refresh = keys
    if stored is None:  # the proposal first, as MCwM's batched call (same keys, same episodes)
        both = jax.vmap(lambda th, k: rollout(env, policy, th, k, N))(
            jnp.stack([new_theta, theta]), jnp.stack([key_estimate, key_refresh]))
        steps = jnp.sum(both.lengths)
    else:
        fresh = rollout(env, policy, new_theta, key_estimate, N)
        both = jax.tree.map(lambda a, b: jnp.stack([a, b]), fresh, stored)
        steps = jnp.sum(fresh.lengths)
    G, L, R = score(config, phi, both)
    reset = _blown_up(config, L)
    prop_traj, cur_traj = (jax.tree.map(lambda x: x[i], both) for i in (0, 1))
    return StepEvaluation(
        current=_estimate(config, G[1], L[1], R[1], cur_traj, temperature, reset),
        proposal=_estimate(config, G[0], L[0], R[0], prop_traj, temperature, reset),
        current_trajectories=cur_traj, proposal_trajectories=prop_traj,
        scored_errors=jnp.concatenate([L[1], L[0]]), curiosity_reset=reset,
        bootstrap_ess=jnp.float32(jnp.nan), used_fallback=jnp.bool_(False), env_steps=steps)


def importance_sampled(config: Any, keys, theta, new_theta, stored, phi, temperature) -> StepEvaluation:
    """Sec. IV-B: theta's N fresh episodes score theta' too, by importance sampling or TD.

    ``"bootstrap"``: IS; ``"td"``: the first-order TD estimator. Where the weights' ESS is
    below ``ess_threshold * N`` the proposal gets N fresh episodes of its own (the fallback).

    Parameters
    ----------
    config, keys, theta, new_theta, stored, phi, temperature
        The strategies' signature: ``CAMEOConfig``, (estimate, refresh) keys, both points,
        the stored episodes or None, Phi, T / beta.

    Returns
    -------
    StepEvaluation
    """
    env, policy, N, mu, lam, gamma = (config.env, config.policy, config.num_episodes,
                                      config.mu, config.curiosity_weight, config.gamma)
    key_estimate, key_refresh = keys
    cur_traj = rollout(env, policy, theta, key_refresh, N)
    G_cur, L_cur, R_cur = score(config, phi, cur_traj)
    reset = _blown_up(config, L_cur)
    L_cur, R_cur = jnp.where(reset, 0.0, L_cur), jnp.where(reset, mu * G_cur, R_cur)

    log_w = bs.log_weights(policy, new_theta, cur_traj)
    ess = bs.effective_sample_size(log_w)
    fallback = ess < config.ess_threshold * N
    if config.evaluation == "bootstrap":
        log_u_is = bs.log_is_utility(log_w, R_cur, temperature, config.self_normalised)
        ret_is = bs.is_mean(log_w, cur_traj.returns(1.0))
        err_is = bs.is_mean(log_w, L_cur)  # the IS estimate the target used
    else:  # "td": first-order return estimate on theta's episodes, V refitted every step
        value = bs.fit_value(cur_traj, gamma)
        G_td = bs.td_first_order_returns(policy, new_theta, cur_traj, value, gamma)
        # The proposal's L is theta's L, unweighted (zeroth order): what is reported too.
        log_u_is = log_mean_exp_utility(mu * G_td + lam * L_cur, temperature)
        ret_is = jnp.mean(G_td) if gamma == 1.0 else bs.is_mean(log_w, cur_traj.returns(1.0))
        err_is = jnp.mean(L_cur)

    fresh = rollout(env, policy, new_theta, key_estimate, N, active=fallback)
    G_f, L_f, R_f = score(config, phi, fresh)
    late = _blown_up(config, L_f, fallback) & ~reset  # only the fallback episodes' L blew up
    reset = reset | late
    current = _estimate(config, G_cur, L_cur, R_cur, cur_traj, temperature, late)
    own = _estimate(config, G_f, L_f, R_f, fresh, temperature, late)
    importance = Estimate(log_u_is, ret_is, err_is, bs.is_mean(log_w, cur_traj.lengths.astype(jnp.float32)))
    return StepEvaluation(
        current=current,
        proposal=jax.tree.map(lambda f, i: jnp.where(fallback, f, i), own, importance),
        current_trajectories=cur_traj,
        proposal_trajectories=jax.tree.map(lambda f, c: jnp.where(fallback, f, c), fresh, cur_traj),
        scored_errors=L_cur, curiosity_reset=reset,
        bootstrap_ess=ess, used_fallback=fallback,
        env_steps=jnp.sum(cur_traj.lengths) + jnp.sum(fresh.lengths))


EVALUATION_STRATEGIES = {"rollout": fresh_rollouts, "bootstrap": importance_sampled, "td": importance_sampled}


# --- Phi's update --------------------------------------------------------------------------


def accepted_trajectories(ev: StepEvaluation, accepted: Array) -> Trajectories:
    """The episodes of the point the chain moved to.

    Parameters
    ----------
    ev : StepEvaluation
    accepted : Array
        bool.

    Returns
    -------
    Trajectories
    """
    return jax.tree.map(lambda p, c: jnp.where(accepted, p, c),
                        ev.proposal_trajectories, ev.current_trajectories)


def train_curiosity(config: Any, rng_key: Array, phi, step: Array, ev: StepEvaluation,
                    accepted: Array):
    """Phi after the MH test: reset if it blew up, else trained unless frozen.

    Error scale and weights are trained on the proposal's episodes (the paper) or the accepted
    point's, unless frozen (``freeze_after``); skipped, not masked, once no chain trains
    (``batching.when_any``).

    Parameters
    ----------
    config : CAMEOConfig
    rng_key : Array
        The step's key (reset and training streams).
    phi : CuriosityState
    step : Array
        The chain's step (the clock of ``freeze_after``).
    ev : StepEvaluation
    accepted : Array
        bool.

    Returns
    -------
    tuple
        ``(phi, loss, nonfinite, trained)``.
    """
    cfg, A = config.curiosity, config.env.action_width

    def reset(phi, key):
        return curiosity_net.init(cfg, key, config.env.obs_size, A)

    # A fresh Phi only where it blew up (drawn only when some chain needs one).
    phi = when_any(ev.curiosity_reset, reset, lambda phi, key: phi, phi, stream(rng_key, "reset"))
    enabled = jnp.bool_(True) if config.freeze_after is None else step < config.freeze_after
    enabled = enabled & ~ev.curiosity_reset
    phi = curiosity_net.update_error_scale(cfg, phi, ev.scored_errors, enabled)
    traj = ev.proposal_trajectories if cfg.train_on == "proposal" else accepted_trajectories(ev, accepted)

    def train(phi, key, traj, enabled):
        return curiosity_net.update(cfg, phi, key, traj, A, enabled)

    def frozen(phi, key, traj, enabled):
        return phi, curiosity_net.CuriosityUpdate(jnp.float32(jnp.nan), jnp.bool_(False))

    phi, upd = when_any(enabled, train, frozen, phi, stream(rng_key, "train"), traj, enabled)
    return phi, upd.loss, upd.nonfinite, enabled
