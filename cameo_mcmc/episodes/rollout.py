"""Batched episodes of a policy in an environment: one jitted program, no Python loop per step.

``rollout`` runs ``num_episodes`` episodes of pi_theta from independent resets. Time is a
``lax.scan`` over chunks of ``chunk_size`` steps, each chunk a ``lax.cond`` that skips the
simulation once every episode has ended (episodes of near-random policies end after ~10 of 500
steps: a fixed-length scan would be mostly padding); episodes are a batch dimension.
Actions are drawn by the policy's ``act`` from the entries of one ``jax.random.uniform`` array
per rollout (one per step and episode, ``policy.noise_shape`` of them per step: the inverse CDF
of a softmax, the inverse normal CDF of each component of a Gaussian's action; results do not
depend on ``chunk_size``), which is cheaper than splitting a key and calling ``categorical``
every step. Each chunk computes its
own rows of that array (``uniform_rows``, threefry keys), so chunks skipped by the early exit
draw nothing (the same draws bit for bit; docs/benchmarks.md compares it with drawing every
step up front).
Everything after the end of an episode is masked: the state is frozen there, rewards and
log-probabilities are zero.

``rollout`` is vmappable over theta and key, which is how many chains run at once.
"""

from __future__ import annotations

from functools import lru_cache, partial
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend.random import threefry2x32_p

from ..envs.base import Array, Environment
from ..keys import as_key
from .policy import MLPPolicy, check_fits


class Trajectories(NamedTuple):
    """A batch of episodes, ``[episode, time]``: H = ``env.max_steps`` time steps (H is the
    horizon in the code; T is always the temperature).

    ``obs[e, t]`` is the observation the action ``actions[e, t]`` was taken in;
    ``mask[e, t]`` marks the steps that happened. After an episode ends ``obs`` repeats its
    last observation, and ``final_obs[e]`` is the observation after its last step.

    Attributes
    ----------
    obs : Array
        ``[E, H, obs_size]`` float32.
    actions : Array
        ``[E, H]`` int32, 0 where masked; continuous: ``[E, H, action_size]`` float32.
    rewards : Array
        ``[E, H]`` float32, 0 where masked.
    log_probs : Array
        ``[E, H]`` float32, log pi_theta(a_t | s_t), 0 where masked.
    mask : Array
        ``[E, H]`` bool: the steps that happened.
    terminated, truncated : Array
        ``[E]`` bool: ended by the task; cut at ``max_steps``.
    final_obs : Array
        ``[E, obs_size]``.
    """

    obs: Array  # [E, H, obs_size] float32
    actions: Array  # [E, H] int32, 0 where masked; continuous: [E, H, action_size] float32
    rewards: Array  # [E, H] float32, 0 where masked
    log_probs: Array  # [E, H] float32, log pi_theta(a_t | s_t), 0 where masked
    mask: Array  # [E, H] bool
    terminated: Array  # [E] bool: ended by the task
    truncated: Array  # [E] bool: cut at max_steps
    final_obs: Array  # [E, obs_size]

    @property
    def lengths(self) -> Array:
        """Number of steps of each episode, ``[E]``."""
        return self.mask.sum(axis=-1)

    def returns(self, gamma: float = 1.0) -> Array:
        """Discounted return G = sum_t gamma^t r_t over the valid steps, ``[E]``."""
        H = self.rewards.shape[-1]
        discount = jnp.asarray(gamma, jnp.float32) ** jnp.arange(H, dtype=jnp.float32)
        return jnp.sum(jnp.where(self.mask, self.rewards, 0.0) * discount, axis=-1)

    def next_obs(self) -> Array:
        """s_{t+1} for every step, ``[E, H, obs_size]`` (valid where ``mask``)."""
        return jnp.concatenate([self.obs[..., 1:, :], self.final_obs[..., None, :]], axis=-2)


def default_chunk_size(env: Environment) -> int:
    return max(10, env.max_steps // 10)


def _check_inputs(env: Any, policy: MLPPolicy, theta: Any, num_episodes: Any) -> None:
    if not isinstance(env, Environment):
        raise ValueError(f"env must be a cameo_mcmc environment (envs.make), got {type(env)}")
    if not isinstance(num_episodes, (int, np.integer)) or isinstance(num_episodes, bool) or num_episodes < 1:
        raise ValueError(f"num_episodes must be an integer >= 1, got {num_episodes!r}")
    check_fits(policy, env)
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
    chunk_size: int | None = None,
    active: Array | bool = True,
    action_uniforms: Array | None = None,
    reset_uniforms: Array | None = None,
) -> Trajectories:
    """Run ``num_episodes`` independent episodes of pi_theta in ``env``.

    ``active`` (a boolean, traced values allowed) runs the episodes only where it is true;
    otherwise the trajectories are empty (all masked). Vmapped over chains, episodes of the
    inactive chains cost nothing, and a batch with no active chain skips the simulation:
    this is how a kernel runs episodes "only for the chains that need them" without a
    ``cond`` that vmap would turn into computing both branches.

    ``chunk_size`` is the number of steps between early-exit checks; ``chunk_size =
    env.max_steps`` gives a single fixed-length scan (no early exit). The default,
    ``max(10, max_steps // 10)``, trades the early exit on short episodes against the checks'
    cost on long ones (docs/benchmarks.md, ``benchmarks/rollouts.py``).

    ``action_uniforms`` (``[num_episodes, max_steps, *policy.noise_shape]`` in [0, 1)) are the
    uniforms that pick the actions (``policy.act``: the inverse CDF of pi_theta(. | s_t)); by default they are drawn from ``key``,
    and passing those same draws gives the same episodes. Given explicitly, they are the
    common random numbers of the correlated pseudo-marginal kernel; resets and env steps
    still draw from ``key``, unless ``reset_uniforms`` (``[num_episodes, env.reset_uniforms]``
    in [0, 1)) are given too: then each episode starts from ``env.reset_from_uniforms``, the
    same reset as from a key that draws those uniforms (cartpole and acrobot are otherwise
    deterministic, so the episodes are then a function of theta and the uniforms alone).

    Parameters
    ----------
    env : Environment
    policy : Policy
    theta : Array
        ``[num_params]``: vmap over chains.
    key : Array
        The episodes' randomness.
    num_episodes : int
    chunk_size : int, optional
    active : bool or Array
    action_uniforms, reset_uniforms : Array, optional

    Returns
    -------
    Trajectories
        ``[num_episodes, env.max_steps, ...]``.
    """
    _check_inputs(env, policy, theta, num_episodes)
    key = as_key(key, "key")
    if chunk_size is None:
        chunk_size = default_chunk_size(env)
    if not isinstance(chunk_size, int) or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    if getattr(env, "host", False):
        if active is not True:
            raise ValueError("active is not supported for host-side (gymnasium) environments")
        return _host_rollout(env, policy, theta, key, int(num_episodes))
    active = jnp.asarray(active, bool).reshape(())
    action_uniforms, reset_uniforms = check_uniforms(env, policy, num_episodes, action_uniforms, reset_uniforms)
    return _jax_rollout(env, policy, theta, key, active, action_uniforms, reset_uniforms, int(num_episodes),
                        min(chunk_size, env.max_steps))


def check_uniforms(env: Environment, policy: MLPPolicy, num_episodes: int, action_uniforms: Array | None,
                   reset_uniforms: Array | None) -> tuple[Array | None, Array | None]:
    """Given action / reset uniforms checked for shape, as float32 (None stays None)."""
    if action_uniforms is not None:
        want = (num_episodes, env.max_steps, *policy.noise_shape)
        if np.shape(action_uniforms) != want:
            raise ValueError(f"action_uniforms must have shape [num_episodes, max_steps, *policy.noise_shape] = "
                             f"{want}, got {np.shape(action_uniforms)}")
        action_uniforms = jnp.asarray(action_uniforms, jnp.float32)
    if reset_uniforms is not None:
        if action_uniforms is None:
            raise ValueError("reset_uniforms go with action_uniforms (common random numbers for both)")
        if np.shape(reset_uniforms) != (num_episodes, env.reset_uniforms):
            raise ValueError(f"reset_uniforms must have shape [num_episodes, env.reset_uniforms] = "
                             f"{(num_episodes, env.reset_uniforms)}, got {np.shape(reset_uniforms)}")
        reset_uniforms = jnp.asarray(reset_uniforms, jnp.float32)
    return action_uniforms, reset_uniforms


EVALUATION_BLOCK = 4  # policies per call of ``batched_rollout``'s compiled program


@lru_cache(maxsize=64)
def batched_rollout(env: Environment, policy: MLPPolicy, num_episodes: int,
                    block: int = EVALUATION_BLOCK) -> Callable:
    """``f(thetas [M, D], keys [M]) -> Trajectories [M, E, ...]``: ``jit(vmap(rollout))`` over
    blocks of ``block`` policies (the last block padded), so one compiled program per (env,
    policy, num_episodes) serves every M (4 final policies, 100 retained draws, a pool of
    episodes), and evaluation code that runs again (reports, summaries, portfolios) does not
    compile again. Policy m's episodes depend on ``keys[m]`` alone, not on M or the block."""
    one_block = jax.jit(jax.vmap(lambda th, k: rollout(env, policy, th, k, num_episodes)))

    def evaluate(thetas: Array, keys: Array) -> Trajectories:
        thetas, m = jnp.asarray(thetas), len(keys)
        if m == 0:
            return one_block(thetas, keys)
        pad = -m % block
        if pad:
            thetas = jnp.concatenate([thetas, jnp.repeat(thetas[-1:], pad, axis=0)])
            keys = jnp.concatenate([keys, jnp.repeat(keys[-1:], pad, axis=0)])
        parts = [one_block(thetas[i:i + block], keys[i:i + block]) for i in range(0, m + pad, block)]
        return jax.tree.map(lambda *xs: jnp.concatenate(xs)[:m], *parts)

    return evaluate


def action_uniforms(env: Environment, key: Array, num_episodes: int,
                    chunk_size: int | None = None, noise_shape: tuple = ()) -> Array:
    """The uniforms ``rollout(env, policy, theta, key, num_episodes)`` draws for its actions,
    ``[num_episodes, max_steps, *noise_shape]`` (``noise_shape``: the policy's)."""
    chunk_size = min(chunk_size or default_chunk_size(env), env.max_steps)
    k_act = jax.random.split(as_key(key, "key"), 3)[1]
    return _uniforms(k_act, num_episodes, env.max_steps, chunk_size, noise_shape)[:, : env.max_steps]


def _uniforms(k_act, num_episodes, max_steps, chunk_size, noise_shape=()):
    """``[E, H_pad, *noise_shape]``: one uniform array ``[H_pad, E * prod(noise_shape)]``, a row a step."""
    n_chunks = -(-max_steps // chunk_size)
    k = int(np.prod(noise_shape, dtype=int))
    u = jax.random.uniform(k_act, (n_chunks * chunk_size, num_episodes * k))
    return jnp.moveaxis(u.reshape(n_chunks * chunk_size, num_episodes, *noise_shape), 0, 1)


def _rows_computable(keys: Array) -> bool:
    """Whether ``uniform_rows`` reproduces ``jax.random.uniform`` for these keys."""
    return (jax.config.jax_threefry_partitionable
            and str(jax.random.key_impl(keys)) == "threefry2x32")


def uniform_rows(key: Array, start: Array | int, rows: int, columns: int) -> Array:
    """Rows ``[start, start + rows)`` of ``jax.random.uniform(key, (R, columns))`` (any R past
    them), computed on their own, for one threefry key. Partitionable threefry makes entry
    [t, e] a function of the key and of its flat index t * columns + e alone: the counter pair
    (0, index) hashed, the two words xor-ed, the top 23 bits the float's mantissa in [1, 2),
    minus 1 (jax.random's own construction; ``tests/episodes/test_rollout.py`` checks it equals
    jax.random.uniform bit for bit)."""
    k1, k2 = jax.random.key_data(key)
    t = jnp.asarray(start, jnp.uint32) + jnp.arange(rows, dtype=jnp.uint32)
    lo = t[:, None] * jnp.uint32(columns) + jnp.arange(columns, dtype=jnp.uint32)[None, :]
    b1, b2 = threefry2x32_p.bind(k1, k2, jnp.zeros_like(lo), lo)
    mantissa = jax.lax.shift_right_logical(b1 ^ b2, jnp.uint32(32 - 23)) | jnp.uint32(0x3F800000)
    return jnp.maximum(0.0, jax.lax.bitcast_convert_type(mantissa, jnp.float32) - 1.0)


@partial(jax.jit, static_argnums=(0, 1, 7, 8))
def _jax_rollout(env, policy, theta, key, active, uniforms, resets, num_episodes, chunk_size):
    if uniforms is None:
        out = _batched(env, policy, num_episodes, chunk_size)(theta[None], key[None], active[None])
    elif resets is None:
        out = _batched(env, policy, num_episodes, chunk_size, given=True)(
            theta[None], key[None], active[None], uniforms[None])
    else:
        out = _batched(env, policy, num_episodes, chunk_size, given=True, given_resets=True)(
            theta[None], key[None], active[None], uniforms[None], resets[None])
    return jax.tree.map(lambda x: x[0], out)


def _batched(env, policy, num_episodes, chunk_size, given=False, given_resets=False):
    """The rollout of B thetas at once, ``f(thetas [B, D], keys [B]) -> Trajectories [B, ...]``.

    Chains are a batch dimension *inside* the early-exit test, so "all episodes done" stays
    one scalar. A plain ``vmap`` would batch that predicate and turn the skipping ``cond``
    into a ``select`` that computes both branches; ``custom_vmap`` sends ``vmap(rollout)``
    (and nested vmaps, flattened) here instead.
    """

    @jax.custom_batching.custom_vmap
    def f(thetas, keys, active, *uniforms):
        return _rollout_chains(env, policy, thetas, keys, active, num_episodes, chunk_size,
                               uniforms[0] if given else None, uniforms[1] if given_resets else None)

    @f.def_vmap
    def rule(axis_size, in_batched, *args):
        args = [
            x if batched else jnp.broadcast_to(x, (axis_size, *x.shape))
            for x, batched in zip(args, in_batched)
        ]
        thetas, keys, active = args[:3]
        inner = thetas.shape[1]
        rest = [u.reshape(-1, *u.shape[2:]) for u in args[3:]]
        out = f(thetas.reshape(-1, thetas.shape[-1]), keys.reshape(-1), active.reshape(-1), *rest)
        out = jax.tree.map(lambda x: x.reshape(axis_size, inner, *x.shape[1:]), out)
        return out, jax.tree.map(lambda _: True, out)

    return f


def _rollout_chains(env, policy, thetas, keys, active, num_episodes, chunk_size, given_uniforms=None,
                    given_resets=None):
    B, E, H, C = thetas.shape[0], num_episodes, env.max_steps, chunk_size
    n_chunks = -(-H // C)
    split3 = jax.vmap(lambda k: jax.random.split(k, 3))(keys)
    k_reset, k_act, k_env = split3[:, 0], split3[:, 1], split3[:, 2]
    reset_keys = jax.vmap(lambda k: jax.random.split(k, E))(k_reset)
    if given_resets is None:
        obs0, state0 = jax.vmap(jax.vmap(env.reset))(reset_keys)  # [B, E, ...]
    else:
        obs0, state0 = jax.vmap(jax.vmap(env.reset_from_uniforms))(given_resets)
    step = jax.vmap(jax.vmap(env.step))
    act = jax.vmap(policy.act)  # [B, D], [B, E, O], [B, E, *noise] -> actions [B, E, ...], log-probs [B, E]
    noise = tuple(policy.noise_shape)
    K = int(np.prod(noise, dtype=int))

    def one_step(carry, xs):
        state, obs, done = carry
        u, t = xs  # u [B, E, *noise]
        action, logp = act(thetas, obs, u)
        if env.stochastic:
            step_keys = jax.vmap(lambda k: jax.random.split(jax.random.fold_in(k, t), E))(k_env)
        else:
            step_keys = jnp.broadcast_to(k_env[:, None], (B, E))
        nobs, nstate, reward, term, trunc = step(step_keys, state, action)
        valid = ~done
        keep = lambda new, old: jnp.where(  # noqa: E731
            valid.reshape(valid.shape + (1,) * (new.ndim - 2)), new, old
        )
        out = (obs, keep(action, jnp.zeros_like(action)), jnp.where(valid, reward, 0.0),
               jnp.where(valid, logp, 0.0), valid, valid & term, valid & trunc & ~term)
        state = jax.tree.map(keep, nstate, state)
        obs = keep(nobs, obs)
        return (state, obs, done | term | trunc), out

    # One uniform per (step, episode), the entries of one jax.random.uniform array per chain:
    # the chunking (early exit) does not change which actions are drawn. Under threefry each
    # chunk computes its own rows (a chunk skipped by the early exit draws nothing); other
    # key implementations draw the whole array up front.
    lazy = given_uniforms is None and _rows_computable(k_act)
    if given_uniforms is not None:  # [B, E, H, *noise]; the padding steps never run (episodes end at max_steps)
        pad = ((0, 0), (0, 0), (0, n_chunks * C - H)) + ((0, 0),) * len(noise)
        uniforms = jnp.pad(given_uniforms, pad, constant_values=0.5)
    elif not lazy:
        uniforms = jax.vmap(lambda k: _uniforms(k, E, H, C, noise))(k_act)  # [B, E, H_pad, *noise]
    if not lazy:
        uniforms = jnp.moveaxis(uniforms, 2, 0)  # [H_pad, B, E, *noise]

    def chunk_uniforms(i):  # [C, B, E, *noise]
        if lazy:
            rows = jax.vmap(lambda k: uniform_rows(k, i * C, C, E * K))(k_act)  # [B, C, E * K]
            return jnp.swapaxes(rows.reshape(B, C, E, *noise), 0, 1)
        return jax.lax.dynamic_slice_in_dim(uniforms, i * C, C, axis=0)

    def run_chunk(inner, i):
        return jax.lax.scan(one_step, inner, (chunk_uniforms(i), i * C + jnp.arange(C)))

    done0 = jnp.broadcast_to(~active[:, None], (B, E))
    out_shapes = jax.eval_shape(run_chunk, (state0, obs0, done0), 0)[1]

    def skip_chunk(inner, i):  # every episode has ended: nothing left to simulate
        return inner, jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), out_shapes)

    def chunk(inner, i):
        return jax.lax.cond(jnp.all(inner[2]), skip_chunk, run_chunk, inner, i)

    init = (state0, obs0, done0)
    (_, final_obs, _), outs = jax.lax.scan(chunk, init, jnp.arange(n_chunks))
    bufs = tuple(x.reshape(n_chunks * C, *x.shape[2:]) for x in outs)
    terminated, truncated = bufs[5].any(0), bufs[6].any(0)
    obs, actions, rewards, log_probs, mask = (jnp.moveaxis(b[:H], 0, 2) for b in bufs[:5])
    # Chunks skipped by the early exit hold zeros: after the end, obs is the final obs.
    obs = jnp.where(mask[..., None], obs, final_obs[:, :, None, :])
    return Trajectories(obs, actions, rewards, log_probs, mask, terminated, truncated, final_obs)


def _host_rollout(env, policy, theta, key, num_episodes):
    """Episodes in gymnasium on the host, through ``jax.pure_callback``."""
    E, H, d = num_episodes, env.max_steps, env.obs_size
    k_seed, k_act = jax.random.split(key)
    seeds = jax.random.randint(k_seed, (E,), 0, np.iinfo(np.int32).max, jnp.int32)
    uniforms = jax.random.uniform(k_act, (E, H), jnp.float32)
    shapes = (
        jax.ShapeDtypeStruct((E, H, d), jnp.float32),
        jax.ShapeDtypeStruct((E, H), jnp.int32),
        jax.ShapeDtypeStruct((E, H), jnp.float32),
        jax.ShapeDtypeStruct((E, H), jnp.float32),
        jax.ShapeDtypeStruct((E, H), jnp.bool_),
        jax.ShapeDtypeStruct((E,), jnp.bool_),
        jax.ShapeDtypeStruct((E,), jnp.bool_),
        jax.ShapeDtypeStruct((E, d), jnp.float32),
    )

    def host(theta, seeds, uniforms):
        return env.run_episodes(
            policy.numpy_logits, np.asarray(theta), np.asarray(seeds), np.asarray(uniforms)
        )

    out = jax.pure_callback(host, shapes, theta, seeds, uniforms, vmap_method="sequential")
    return Trajectories(*out)
