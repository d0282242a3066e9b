"""Trajectory bootstrap (paper Sec. IV-B): score a proposal on the current point's episodes.

Importance sampling. The current point theta ran N episodes tau_i ~ pi_theta; for a
proposal theta' each gets the weight w_i = prod_t pi_theta'(a_t|s_t) / pi_theta(a_t|s_t)
(log space, valid steps only), and

    plain:            U_hat(theta') = (1/N) sum_i w_i exp(R_i / T)             (unbiased)
    self-normalised:  U_hat(theta') = sum_i w_i exp(R_i / T) / sum_i w_i       (consistent)

so a step runs N episodes instead of 2N. The weights degenerate as theta' moves away from
theta; their effective sample size ESS = (sum w)^2 / sum w^2 is reported, and below a
threshold the kernel falls back to fresh episodes.

First-order TD estimator (the paper's derivation, Eq. after IV-B). With a value estimate V
of pi_theta and per-step ratios rho_t = pi_theta'(a_t|s_t) / pi_theta(a_t|s_t),

    G_hat_i(theta') = G_i + sum_t gamma^t (rho_t - 1) delta_t,
    delta_t = r_t + gamma V(s_{t+1}) (1 - terminal) - V(s_t).

This is the first-order (in theta' - theta) approximation of the return of theta' that
keeps theta's state-visitation distribution, rho_theta' ≈ rho_theta (Kakade & Langford
2002's policy-improvement surrogate, TRPO's L_theta(theta')); the ``- 1`` uses
E_theta[delta] = 0 for V = V_theta to cut variance. It is biased away from theta and not an
unbiased likelihood estimate: with it the chain is a heuristic, not an exact MH chain. V is
a ridge regression of the discounted returns-to-go on (observation, 1), refitted on the
current point's episodes every step and carried in the kernel state.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..envs.base import Array
from .policy import MLPPolicy
from .rollout import Trajectories


def log_weights(policy: MLPPolicy, theta_new: Array, traj: Trajectories) -> Array:
    """log w_i = sum_t [log pi_theta'(a_t|s_t) - log pi_behaviour(a_t|s_t)], ``[E]``."""
    return jnp.sum(jnp.where(traj.mask, step_log_ratios(policy, theta_new, traj), 0.0), axis=-1)


def step_log_ratios(policy: MLPPolicy, theta_new: Array, traj: Trajectories) -> Array:
    """log rho_t per step, ``[E, H]`` (0 where masked)."""
    lp_new = policy.log_prob(theta_new, traj.obs, traj.actions)
    return jnp.where(traj.mask, lp_new - traj.log_probs, 0.0)


def effective_sample_size(log_w: Array) -> Array:
    """(sum w)^2 / sum w^2 from log-weights, in [1, N]."""
    return jnp.exp(2 * jax.nn.logsumexp(log_w) - jax.nn.logsumexp(2 * log_w))


def log_is_utility(log_w: Array, values: Array, temperature: float, self_normalised: bool) -> Array:
    """log of the (plain or self-normalised) IS estimate of E_theta'[exp(values / T)]."""
    log_num = jax.nn.logsumexp(log_w + values / temperature)
    if self_normalised:
        return log_num - jax.nn.logsumexp(log_w)
    return log_num - jnp.log(jnp.float32(log_w.shape[-1]))


def is_mean(log_w: Array, values: Array) -> Array:
    """Self-normalised IS estimate of E_theta'[values] (for reporting, e.g. mean return)."""
    w = jax.nn.softmax(log_w)
    return jnp.sum(w * values)


class LinearValue(NamedTuple):
    """V(s) = [s, 1] . coef."""

    coef: Array  # [obs_size + 1]

    def __call__(self, obs: Array) -> Array:
        return obs @ self.coef[:-1] + self.coef[-1]


def returns_to_go(traj: Trajectories, gamma: float) -> Array:
    """sum_{k>=t} gamma^(k-t) r_k over valid steps, ``[E, H]``."""

    def back(carry, x):
        r, m = x
        g = jnp.where(m, r + gamma * carry, 0.0)
        return g, g

    rewards = jnp.swapaxes(jnp.where(traj.mask, traj.rewards, 0.0), 0, 1)
    mask = jnp.swapaxes(traj.mask, 0, 1)
    _, g = jax.lax.scan(back, jnp.zeros(rewards.shape[1]), (rewards, mask), reverse=True)
    return jnp.swapaxes(g, 0, 1)


def fit_value(traj: Trajectories, gamma: float, ridge: float = 1e-3) -> LinearValue:
    """Ridge regression of returns-to-go on (obs, 1) over the valid steps."""
    x = jnp.concatenate([traj.obs, jnp.ones(traj.obs.shape[:-1] + (1,))], axis=-1)
    w = traj.mask.astype(jnp.float32)[..., None]
    xw = (x * w).reshape(-1, x.shape[-1])
    y = returns_to_go(traj, gamma).reshape(-1)
    a = xw.T @ x.reshape(-1, x.shape[-1]) + ridge * jnp.eye(x.shape[-1])
    b = xw.T @ y
    return LinearValue(jnp.linalg.solve(a, b))


def td_first_order_returns(
    policy: MLPPolicy, theta_new: Array, traj: Trajectories, value: LinearValue, gamma: float
) -> Array:
    """G_hat_i(theta') = G_i + sum_t gamma^t (rho_t - 1) delta_t, ``[E]`` (see module doc)."""
    H = traj.rewards.shape[-1]
    rho = jnp.exp(step_log_ratios(policy, theta_new, traj))
    v = value(traj.obs)
    v_next = value(traj.next_obs())
    last = jnp.arange(H)[None, :] == (traj.lengths[:, None] - 1)
    terminal = last & traj.terminated[:, None]
    delta = traj.rewards + gamma * jnp.where(terminal, 0.0, v_next) - v
    disc = gamma ** jnp.arange(H, dtype=jnp.float32)
    correction = jnp.sum(jnp.where(traj.mask, disc * (rho - 1.0) * delta, 0.0), axis=-1)
    return traj.returns(gamma) + correction
