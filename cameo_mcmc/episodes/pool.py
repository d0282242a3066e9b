"""A slot pool for episodes: the cost is the env steps simulated, not the longest episode's.

``rollout`` runs a batch of episodes in lock-step until the *longest* one ends, and every
episode pays until then. Here the episodes a batch needs are jobs (policy b, episode e), and
``num_slots`` slots step in lock-step inside one ``lax.while_loop``: a slot whose episode ends
writes its job's rewards, length and end flags and takes the next pending job at once (its
reset happens inside the loop), so a slot computes a padding step only once no job is left to
take (the tail of the batch).

Every episode is a function of (theta_b, the batch key b, e) alone, drawn from the same
streams as ``rollout``'s: the resets from ``split(split(key, 3)[0], E)[e]``, the action
uniforms as the entries ``[t, e]`` of ``rollout``'s one uniform array per policy (computed one
slot and step at a time from their threefry counters, ``uniform_at``), the env's step keys from
``split(fold_in(split(key, 3)[2], t), E)[e]``. So the pool gives the episodes of
``rollout(env, policy, theta_b, key_b, E)`` whatever slot ran them and in whatever order
(``tests/episodes/test_pool.py``: rewards, lengths and end flags bit for bit, on every task).
Where XLA evaluates a step in a batch of another shape a float can differ in its last bit;
the tests say where that was found.

What it keeps is what the return-based estimators read (``EpisodeResults``: rewards ``[B, E,
H]``, lengths, end flags; ``returns``/``lengths`` as ``Trajectories`` has them), not the
``[B, E, H, obs]`` trajectories: the trajectory bootstrap, the paper's Phi and the reports
keep using ``rollout``.

``pool_rollout`` is vmappable over (theta, key) like ``rollout``: under ``vmap`` over chains a
``custom_vmap`` rule sends every chain's episodes into one pool, so an estimator that calls it
per chain pools the episodes of all chains of a step (docs/design.md, "The episode engine").
"""

from __future__ import annotations

from functools import lru_cache, partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend.random import threefry2x32_p

from ..envs.base import Array, Environment
from ..keys import as_key
from .policy import MLPPolicy
from .rollout import _check_inputs, _rollout_chains, _rows_computable, _uniforms, check_uniforms, default_chunk_size


class EpisodeResults(NamedTuple):
    """What the pool writes for a batch of episodes, ``[..., episode]``; equal to the
    corresponding fields of ``rollout``'s ``Trajectories`` (``rewards`` 0 after the end)."""

    rewards: Array  # [E, H] float32
    lengths: Array  # [E] int32
    terminated: Array  # [E] bool
    truncated: Array  # [E] bool

    @property
    def mask(self) -> Array:
        return jnp.arange(self.rewards.shape[-1]) < self.lengths[..., None]

    def returns(self, gamma: float = 1.0) -> Array:
        """sum_t gamma^t r_t, ``[E]``: the same reduction as ``Trajectories.returns``."""
        H = self.rewards.shape[-1]
        discount = jnp.asarray(gamma, jnp.float32) ** jnp.arange(H, dtype=jnp.float32)
        return jnp.sum(jnp.where(self.mask, self.rewards, 0.0) * discount, axis=-1)


class PoolStats(NamedTuple):
    """The work of one pool: loop iterations and slot-steps computed against env steps that
    happened (``utilization`` = valid / slot-steps)."""

    iterations: Array  # int32
    slot_steps: Array  # int32: iterations * num_slots
    valid_steps: Array  # int32: the episodes' lengths summed

    @property
    def utilization(self) -> Array:
        return self.valid_steps / jnp.maximum(self.slot_steps, 1)


def uniform_at(key: Array, index: Array) -> Array:
    """Entry ``index`` (flat, uint32) of ``jax.random.uniform(key, shape)`` for any shape that
    holds it, under partitionable threefry (``rollout.uniform_rows``, one entry at a time)."""
    k1, k2 = jax.random.key_data(key)
    lo = jnp.asarray(index, jnp.uint32)
    b1, b2 = threefry2x32_p.bind(k1, k2, jnp.zeros_like(lo), lo)
    mantissa = jax.lax.shift_right_logical(b1 ^ b2, jnp.uint32(32 - 23)) | jnp.uint32(0x3F800000)
    return jnp.maximum(0.0, jax.lax.bitcast_convert_type(mantissa, jnp.float32) - 1.0)


def check_num_slots(num_slots) -> int | None:
    """``num_slots`` as an int >= 1, or None (``auto_slots`` picks them from the batch)."""
    if num_slots is None:
        return None
    if isinstance(num_slots, bool) or not isinstance(num_slots, (int, np.integer)) or num_slots < 1:
        raise ValueError(f"num_slots must be an integer >= 1 (episodes stepped at once), got {num_slots!r}")
    return int(num_slots)


def auto_slots(num_jobs: int) -> int:
    """The slots for a batch of ``num_jobs`` episodes when none are given: about one slot for
    every 8 jobs, a power of two from 8 to 64 (at 64 chains x 5 acrobot episodes 32 slots were
    the fastest of 8-128, docs/benchmarks.md); 0, the lock-step rollout, under 64 jobs, where the
    pool's bookkeeping costs more than the padding it saves."""
    if num_jobs < 64:
        return 0
    return int(min(64, 2 ** int(np.log2(num_jobs // 8))))


def pool_rollout(env: Environment, policy: MLPPolicy, theta: Array, key: Array, num_episodes: int, *,
                 num_slots: int | None = None, action_uniforms: Array | None = None,
                 reset_uniforms: Array | None = None) -> EpisodeResults:
    """``rollout(env, policy, theta, key, num_episodes, action_uniforms=, reset_uniforms=)``'s
    rewards, lengths and end flags, simulated by a pool of ``num_slots`` slots (module
    docstring). Vmapped over (theta, key, uniforms), every chain's episodes share one pool of
    ``num_slots`` slots (None: ``auto_slots`` of the pooled batch)."""
    _check_inputs(env, policy, theta, num_episodes)
    if getattr(env, "host", False):
        raise ValueError("the pool runs JAX environments; a host-side (gymnasium) env uses rollout")
    key = as_key(key, "key")
    given = check_uniforms(env, policy, num_episodes, action_uniforms, reset_uniforms)
    extra = [g for g in given if g is not None]
    out, _ = _pooled(env, policy, int(num_episodes), check_num_slots(num_slots), len(extra))(theta, key, *extra)
    return out


def pool_rollout_batch(env: Environment, policy: MLPPolicy, thetas: Array, keys: Array, num_episodes: int, *,
                       num_slots: int | None = None) -> tuple[EpisodeResults, PoolStats]:
    """``vmap(pool_rollout)`` over ``thetas [B, D]`` and ``keys [B]``, with the pool's work
    (``PoolStats``, what ``benchmarks/pool.py`` reports)."""
    for th in np.asarray(thetas)[:1]:
        _check_inputs(env, policy, th, num_episodes)
    return _batch(env, policy, int(num_episodes), check_num_slots(num_slots), jnp.asarray(thetas, jnp.float32),
                  as_key(keys, "keys"))


@partial(jax.jit, static_argnums=(0, 1, 2, 3))
def _batch(env, policy, num_episodes, num_slots, thetas, keys):
    return _pool(env, policy, thetas, keys, num_episodes, num_slots)


@lru_cache(maxsize=64)
def _pooled(env, policy, num_episodes, num_slots, num_given):
    """``f(theta, key, *uniforms) -> (EpisodeResults, PoolStats)`` for one policy; under
    ``vmap`` (nested ones flattened) all the policies' episodes go to one pool."""

    def pool(thetas, keys, given):
        return _pool(env, policy, thetas, keys, num_episodes, num_slots, *given)

    @jax.custom_batching.custom_vmap
    def f(theta, key, *given):
        out, stats = pool(theta[None], key[None], [g[None] for g in given])
        return jax.tree.map(lambda x: x[0], out), stats

    @f.def_vmap
    def rule(axis_size, in_batched, *args):
        args = [x if b else jnp.broadcast_to(x, (axis_size, *x.shape)) for x, b in zip(args, in_batched)]
        theta, key, given = args[0], args[1], args[2:]
        batch = key.shape  # [axis_size, *inner]: nested vmaps flattened into the pool's policy axis
        out, stats = pool(theta.reshape(-1, theta.shape[-1]), key.reshape(-1),
                          [g.reshape(-1, *g.shape[len(batch):]) for g in given])
        out = jax.tree.map(lambda x: x.reshape(*batch, *x.shape[1:]), out)
        stats = jax.tree.map(lambda x: jnp.broadcast_to(x, (axis_size,)), stats)
        return (out, stats), jax.tree.map(lambda _: True, (out, stats))

    return f


def _refill(ended, next_job, num_jobs, job, t, state0, obs0, nstate, nobs):
    """Slots whose episode ended take the next pending jobs (in slot order) and start them from
    their resets; the others go on with their stepped state. -> (job, t, state, obs, next_job)."""
    rank = jnp.cumsum(ended) - 1
    new_job = next_job + rank
    takes = ended & (new_job < num_jobs)
    job = jnp.where(ended, jnp.where(takes, new_job, num_jobs), job)
    fresh = jnp.where(takes, new_job, 0)
    keep = lambda new, old, m: jnp.where(m.reshape(m.shape + (1,) * (new.ndim - 1)), new, old)  # noqa: E731
    state = jax.tree.map(lambda s0, ns: keep(s0[fresh], ns, takes), state0, nstate)
    obs = keep(obs0[fresh], nobs, takes)
    return job, jnp.where(takes, 0, t + 1), state, obs, next_job + jnp.sum(takes).astype(jnp.int32)


def _pool(env, policy, thetas, keys, num_episodes, num_slots, given_uniforms=None, given_resets=None):
    """The pool over B policies: ``thetas [B, D]``, ``keys [B]`` (optionally rollout's given
    ``[B, E, H, *noise]`` action and ``[B, E, R]`` reset uniforms) -> (EpisodeResults [B, E, ...], PoolStats)."""
    B, E, H = thetas.shape[0], num_episodes, env.max_steps
    J = B * E
    S = min(auto_slots(J) if num_slots is None else num_slots, J)
    if S == 0:
        return _lockstep(env, policy, thetas, keys, num_episodes, given_uniforms, given_resets)
    noise = tuple(policy.noise_shape)
    K = int(np.prod(noise, dtype=int))
    split3 = jax.vmap(lambda k: jax.random.split(k, 3))(keys)
    k_reset, k_act, k_env = split3[:, 0], split3[:, 1], split3[:, 2]
    reset_keys = jax.vmap(lambda k: jax.random.split(k, E))(k_reset)
    if given_resets is None:  # every job's reset, as rollout draws them
        obs0, state0 = jax.vmap(jax.vmap(env.reset))(reset_keys)
    else:
        obs0, state0 = jax.vmap(jax.vmap(env.reset_from_uniforms))(given_resets)
    flat = lambda x: x.reshape(J, *x.shape[2:])  # noqa: E731  job j = (b, e) = divmod(j, E)
    obs0, state0 = flat(obs0), jax.tree.map(flat, state0)
    lazy = given_uniforms is None and _rows_computable(k_act)
    if given_uniforms is not None:
        table = given_uniforms.reshape(J, H, K)
    elif not lazy:  # rollout's whole uniform array, [B, E, H_pad, *noise]
        table = jax.vmap(lambda k: _uniforms(k, E, H, default_chunk_size(env), noise))(k_act)
        table = table.reshape(J, table.shape[2], K)

    def uniforms(job, t):  # [S, *noise]: entry [t, e * K + k] of policy b's uniform array
        if lazy:
            b, e = job // E, job % E
            idx = (t.astype(jnp.uint32)[:, None] * jnp.uint32(E * K) + (e * K).astype(jnp.uint32)[:, None]
                   + jnp.arange(K, dtype=jnp.uint32)[None, :])
            u = jax.vmap(uniform_at)(k_act[b], idx)
        else:
            u = table[job, t]
        return u.reshape(job.shape[0], *noise)

    def step_keys(job, t):
        b, e = job // E, job % E
        if not env.stochastic:
            return k_env[b]
        return jax.vmap(lambda k, tt, ee: jax.random.split(jax.random.fold_in(k, tt), E)[ee])(k_env[b], t, e)

    act = jax.vmap(lambda th, o, u: policy.act(th, o[None], u[None]))
    step = jax.vmap(env.step)
    take = lambda tree, idx: jax.tree.map(lambda x: x[idx], tree)  # noqa: E731

    first = jnp.arange(S, dtype=jnp.int32)
    carry0 = dict(job=first, t=jnp.zeros(S, jnp.int32), state=take(state0, first), obs=obs0[first],
                  next=jnp.int32(S), rewards=jnp.zeros((J + 1, H), jnp.float32), lengths=jnp.zeros(J + 1, jnp.int32),
                  term=jnp.zeros(J + 1, bool), trunc=jnp.zeros(J + 1, bool), iters=jnp.int32(0))

    def cond(c):
        return jnp.any(c["job"] < J)

    def body(c):
        job, t = c["job"], c["t"]
        live = job < J
        safe = jnp.where(live, job, 0)
        action, _ = act(thetas[safe // E], c["obs"], uniforms(safe, t))
        action = action[:, 0]
        nobs, nstate, reward, term, trunc = step(step_keys(safe, t), c["state"], action)
        ended = live & (term | trunc)
        slot_job = jnp.where(live, job, J)  # idle slots write into the spare row J
        rewards = c["rewards"].at[slot_job, jnp.minimum(t, H - 1)].set(jnp.where(live, reward, 0.0))
        lengths = c["lengths"].at[jnp.where(ended, job, J)].set(t + 1)
        tflag = c["term"].at[jnp.where(ended, job, J)].set(term)
        rflag = c["trunc"].at[jnp.where(ended, job, J)].set(trunc & ~term)
        job, t, state, obs, nxt = _refill(ended, c["next"], J, job, t, state0, obs0, nstate, nobs)
        return dict(job=job, t=t, state=state, obs=obs, next=nxt,
                    rewards=rewards, lengths=lengths, term=tflag, trunc=rflag, iters=c["iters"] + 1)

    c = jax.lax.while_loop(cond, body, carry0)
    unflat = lambda x: x[:J].reshape(B, E, *x.shape[1:])  # noqa: E731
    out = EpisodeResults(unflat(c["rewards"]), unflat(c["lengths"]), unflat(c["term"]), unflat(c["trunc"]))
    stats = PoolStats(c["iters"], c["iters"] * S, jnp.sum(c["lengths"][:J]))
    return out, stats


def _lockstep(env, policy, thetas, keys, num_episodes, given_uniforms, given_resets):
    """A batch too small for the pool (``auto_slots`` 0): ``rollout``'s program, its results."""
    active = jnp.ones(thetas.shape[0], bool)
    traj = _rollout_chains(env, policy, thetas, keys, active, num_episodes, default_chunk_size(env),
                           given_uniforms, given_resets)
    lengths = traj.lengths.astype(jnp.int32)
    out = EpisodeResults(traj.rewards, lengths, traj.terminated, traj.truncated)
    longest = jnp.max(lengths).astype(jnp.int32)
    return out, PoolStats(longest, longest * lengths.size, jnp.sum(lengths))


__all__ = ["EpisodeResults", "PoolStats", "auto_slots", "check_num_slots", "pool_rollout", "pool_rollout_batch", "uniform_at"]
