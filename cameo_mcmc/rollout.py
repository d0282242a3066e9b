"""Batched episodes of a policy in an environment: one jitted program, no Python loop per step.

``rollout`` runs ``num_episodes`` episodes of pi_theta from independent resets. Time is a
``lax.scan`` over chunks of ``chunk_size`` steps inside a ``lax.while_loop`` that stops as
soon as every episode has ended (episodes of near-random policies end after ~10 of 500
steps: a fixed-length scan would be ~98 % padding); episodes are a batch dimension.
Actions are drawn by inverse CDF from uniforms pre-drawn per chunk, which is cheaper than
splitting a key every step (see shared/PERFORMANCE-NOTES.md). Everything after the end of
an episode is masked: the state is frozen there, rewards and log-probabilities are zero.

``rollout`` is vmappable over theta and key, which is how many chains run at once.
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .envs.base import Array, Environment, is_concrete
from .policy import MLPPolicy

DEFAULT_CHUNK = 32


class Trajectories(NamedTuple):
    """A batch of episodes, ``[episode, time]`` with time = ``env.max_steps``.

    ``obs[e, t]`` is the observation the action ``actions[e, t]`` was taken in;
    ``mask[e, t]`` marks the steps that happened. After an episode ends ``obs`` repeats its
    last observation, and ``final_obs[e]`` is the observation after its last step.
    """

    obs: Array  # [E, T, obs_size] float32
    actions: Array  # [E, T] int32
    rewards: Array  # [E, T] float32, 0 where masked
    log_probs: Array  # [E, T] float32, log pi_theta(a_t | s_t), 0 where masked
    mask: Array  # [E, T] bool
    terminated: Array  # [E] bool: ended by the task
    truncated: Array  # [E] bool: cut at max_steps
    final_obs: Array  # [E, obs_size]

    @property
    def lengths(self) -> Array:
        """Number of steps of each episode, ``[E]``."""
        return self.mask.sum(axis=-1)

    def returns(self, gamma: float = 1.0) -> Array:
        """Discounted return G = sum_t gamma^t r_t over the valid steps, ``[E]``."""
        T = self.rewards.shape[-1]
        discount = jnp.asarray(gamma, jnp.float32) ** jnp.arange(T, dtype=jnp.float32)
        return jnp.sum(jnp.where(self.mask, self.rewards, 0.0) * discount, axis=-1)

    def next_obs(self) -> Array:
        """s_{t+1} for every step, ``[E, T, obs_size]`` (valid where ``mask``)."""
        return jnp.concatenate([self.obs[..., 1:, :], self.final_obs[..., None, :]], axis=-2)


def _check_inputs(env: Any, policy: MLPPolicy, theta: Any, num_episodes: Any) -> None:
    if not isinstance(env, Environment):
        raise ValueError(f"env must be a cameo_mcmc environment (envs.make), got {type(env)}")
    if not isinstance(num_episodes, (int, np.integer)) or isinstance(num_episodes, bool) or num_episodes < 1:
        raise ValueError(f"num_episodes must be an integer >= 1, got {num_episodes!r}")
    if policy.obs_size != env.obs_size or policy.num_actions != env.num_actions:
        raise ValueError(
            f"policy (obs_size={policy.obs_size}, num_actions={policy.num_actions}) does not "
            f"match env {env.name} (obs_size={env.obs_size}, num_actions={env.num_actions})"
        )
    policy.check_theta(theta)
    if np.ndim(theta) != 1:
        raise ValueError(
            f"theta must be one flat vector [num_params]; vmap rollout over chains, got "
            f"shape {np.shape(theta)}"
        )


def rollout(
    env: Environment,
    policy: MLPPolicy,
    theta: Array,
    key: Array,
    num_episodes: int,
    *,
    chunk_size: int = DEFAULT_CHUNK,
) -> Trajectories:
    """Run ``num_episodes`` independent episodes of pi_theta in ``env``.

    ``chunk_size`` is the number of steps between early-exit checks; ``chunk_size =
    env.max_steps`` gives a single fixed-length scan (no early exit).
    """
    _check_inputs(env, policy, theta, num_episodes)
    if not isinstance(chunk_size, int) or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    if getattr(env, "host", False):
        return _host_rollout(env, policy, theta, key, int(num_episodes))
    return _jax_rollout(env, policy, theta, key, int(num_episodes), min(chunk_size, env.max_steps))


@partial(jax.jit, static_argnums=(0, 1, 4, 5))
def _jax_rollout(env, policy, theta, key, num_episodes, chunk_size):
    E, T, C = num_episodes, env.max_steps, chunk_size
    n_chunks = -(-T // C)
    k_reset, k_act, k_env = jax.random.split(key, 3)
    obs0, state0 = jax.vmap(env.reset)(jax.random.split(k_reset, E))
    step = jax.vmap(env.step, in_axes=(0, 0, 0))

    def one_step(carry, xs):
        state, obs, done = carry
        u, t = xs
        logp_all = jax.nn.log_softmax(policy.logits(theta, obs), axis=-1)  # [E, A]
        cdf = jnp.cumsum(jnp.exp(logp_all), axis=-1)
        action = jnp.sum(u[:, None] > cdf[:, :-1], axis=-1).astype(jnp.int32)
        logp = jnp.take_along_axis(logp_all, action[:, None], axis=-1)[:, 0]
        if env.stochastic:
            keys = jax.random.split(jax.random.fold_in(k_env, t), E)
        else:
            keys = jnp.broadcast_to(k_env, (E, *k_env.shape))
        nobs, nstate, reward, term, trunc = step(keys, state, action)
        valid = ~done
        keep = lambda new, old: jnp.where(  # noqa: E731
            valid.reshape(valid.shape + (1,) * (new.ndim - 1)), new, old
        )
        out = (obs, action, jnp.where(valid, reward, 0.0), jnp.where(valid, logp, 0.0), valid,
               valid & term, valid & trunc & ~term)
        state = jax.tree.map(keep, nstate, state)
        obs = keep(nobs, obs)
        return (state, obs, done | term | trunc), out

    buffers = (
        jnp.zeros((n_chunks * C, E, env.obs_size), jnp.float32),
        jnp.zeros((n_chunks * C, E), jnp.int32),
        jnp.zeros((n_chunks * C, E), jnp.float32),
        jnp.zeros((n_chunks * C, E), jnp.float32),
        jnp.zeros((n_chunks * C, E), bool),
    )
    ended = (jnp.zeros(E, bool), jnp.zeros(E, bool))

    def cond(carry):
        i, (_, _, done), _, _ = carry
        return (i < n_chunks) & ~jnp.all(done)

    def body(carry):
        i, inner, bufs, (term_acc, trunc_acc) = carry
        u = jax.random.uniform(jax.random.fold_in(k_act, i), (C, E), jnp.float32)
        ts = i * C + jnp.arange(C)
        inner, out = jax.lax.scan(one_step, inner, (u, ts))
        bufs = tuple(
            jax.lax.dynamic_update_slice_in_dim(b, o, i * C, axis=0) for b, o in zip(bufs, out[:5])
        )
        ended = (term_acc | out[5].any(0), trunc_acc | out[6].any(0))
        return i + 1, inner, bufs, ended

    init = (jnp.int32(0), (state0, obs0, jnp.zeros(E, bool)), buffers, ended)
    _, (_, final_obs, _), bufs, (terminated, truncated) = jax.lax.while_loop(cond, body, init)
    obs, actions, rewards, log_probs, mask = (jnp.swapaxes(b[:T], 0, 1) for b in bufs)
    return Trajectories(obs, actions, rewards, log_probs, mask, terminated, truncated, final_obs)


def _host_rollout(env, policy, theta, key, num_episodes):
    """Episodes in gymnasium on the host, through ``jax.pure_callback``."""
    E, T, O = num_episodes, env.max_steps, env.obs_size
    k_seed, k_act = jax.random.split(key)
    seeds = jax.random.randint(k_seed, (E,), 0, np.iinfo(np.int32).max, jnp.int32)
    uniforms = jax.random.uniform(k_act, (E, T), jnp.float32)
    shapes = (
        jax.ShapeDtypeStruct((E, T, O), jnp.float32),
        jax.ShapeDtypeStruct((E, T), jnp.int32),
        jax.ShapeDtypeStruct((E, T), jnp.float32),
        jax.ShapeDtypeStruct((E, T), jnp.float32),
        jax.ShapeDtypeStruct((E, T), jnp.bool_),
        jax.ShapeDtypeStruct((E,), jnp.bool_),
        jax.ShapeDtypeStruct((E,), jnp.bool_),
        jax.ShapeDtypeStruct((E, O), jnp.float32),
    )

    def host(theta, seeds, uniforms):
        return env.run_episodes(
            policy.numpy_logits, np.asarray(theta), np.asarray(seeds), np.asarray(uniforms)
        )

    out = jax.pure_callback(host, shapes, theta, seeds, uniforms, vmap_method="sequential")
    return Trajectories(*out)


def episode_returns(trajectories: Trajectories, gamma: float = 1.0) -> Array:
    """Functional alias of ``Trajectories.returns``."""
    return trajectories.returns(gamma)
