"""Chains that do not wait for each other: per-chain kernels on one slot pool of episodes.

``sample`` moves the chains in lock-step: step k of every chain waits for the slowest chain's
episodes of step k. Here a kernel's step is split (``kernels.mcwm.SplitStep``: propose, the
step's episodes, conclude) and one compiled ``lax.while_loop`` runs ``num_slots`` episode slots
for all chains (``episodes.pool``'s slots): a slot whose episode ends takes the next pending
episode of any chain, and a chain whose N (MCwM: 2N) episodes of step k are all done takes its
MH decision at once, writes draw k and enqueues the episodes of step k + 1, whatever the other
chains are doing. Chain c's step k uses the keys it uses under ``sample`` (``split(fold_in(k_steps,
k), C)[c]``, the initial states from the same keys and positions), and its episodes are a function
of (theta, key) alone, so the draws are ``sample``'s; only the order of the work changes
(``tests/sampling/test_asynchronous.py``). Only the exact pseudo-marginal, correlated and MCwM
kernels have a split step so far; the result is a ``SampleResult`` without checkpoints,
progress bar, budget or sharding (``sample`` keeps those).
"""

from __future__ import annotations

import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..envs.base import Array
from ..episodes.pool import EpisodeResults, check_num_slots, uniform_at
from ..episodes.rollout import _rows_computable
from ..kernels.hyperparameters import count
from ..keys import as_key
from .driver import _check_start, _initial_log_target, _initial_positions
from .result import SampleResult


def sample_async(algorithm: Any, rng_key: Array, *, num_chains: int, num_steps: int, num_slots: int = 32,
                 chunk: int = 8, initial_positions: Array | None = None) -> SampleResult:
    """``sample(algorithm, rng_key, num_chains=, num_steps=)``'s draws, with the chains' episodes
    on one pool of ``num_slots`` slots (at most the chains' episodes of a step) and no chain
    waiting for another (module docstring).
    The slots take ``chunk`` env steps between the chains' decisions and refills (a slot whose
    episode ends idles till then): fewer, larger loop iterations against idle slot-steps.
    ``metadata`` adds the pool's ``slot_steps`` and ``valid_steps`` (their ratio: utilization).

    Parameters
    ----------
    algorithm : ModelAlgorithm
        A per-chain kernel of episodes with a split step (``pm``, ``mcwm``, correlated ``pm``).
    rng_key : Array
        As ``sample``'s: the same key gives the same draws.
    num_chains, num_steps : int
    num_slots : int
        The pool's slots.
    chunk : int
        Env steps between decisions.
    initial_positions : Array, optional
        ``[num_chains, num_params]``; the model's policy draws by default.

    Returns
    -------
    SampleResult
    """
    split = getattr(algorithm, "split_step", None)
    if split is None:
        raise ValueError(f"{getattr(algorithm, 'kernel_name', 'this kernel')} has no split step: the asynchronous "
                         f"engine runs the per-chain episode kernels (pm, mcwm, correlated pm); use sample")
    num_chains, num_steps = count("num_chains", num_chains), count("num_steps", num_steps)
    num_slots = min(check_num_slots(num_slots), num_chains * split.num_evaluations * split.estimator.num_episodes)
    t0 = time.perf_counter()
    rng_key = as_key(rng_key)
    k_pos, k_init, k_steps = jax.random.split(rng_key, 3)
    model = algorithm.model
    positions0 = _initial_positions(model, initial_positions, None, k_pos, num_chains)
    if algorithm.init not in _INITS:
        if len(_INITS) > 16:
            _INITS.clear()
        _INITS[algorithm.init] = jax.jit(jax.vmap(algorithm.init))
    states = _INITS[algorithm.init](positions0, jax.random.split(k_init, num_chains))
    _check_start(_initial_log_target(states))
    run = _program(split, num_chains, num_steps, num_slots, count("chunk", chunk))
    positions, infos, final, stats = run(states, jax.random.key_data(k_steps))
    jax.block_until_ready(positions)
    metadata = {
        "kernel": algorithm.kernel_name, "hyperparameters": dict(algorithm.hyperparameters),
        "model": getattr(model, "name", None), "num_chains": num_chains, "num_steps": num_steps,
        "evaluation_episodes": 0, "engine": f"asynchronous, {num_slots} slots",
        "slot_steps": int(stats[0]), "valid_steps": int(stats[1]), "wall_time_s": time.perf_counter() - t0,
    }
    return SampleResult(positions, infos, final, positions0, None, metadata)


_PROGRAMS: dict = {}
_INITS: dict = {}


def _program(split, C: int, K: int, S: int, chunk: int):
    key = (id(split), C, K, S, chunk)
    if key not in _PROGRAMS:
        if len(_PROGRAMS) > 16:
            _PROGRAMS.clear()
        _PROGRAMS[key] = (split, jax.jit(lambda states, k: _run(split, C, K, S, chunk, states, k)))
    return _PROGRAMS[key][1]


def _take(tree, i):
    return jax.tree.map(lambda x: x[i], tree)


def _ready(done: Array, jobs: int, k: Array, num_steps: int) -> Array:
    """The chains whose step's episodes have all ended (and that have steps left)."""
    return (done == jobs) & (k < num_steps)


def _where(mask, new, old):
    """``new`` on the chains where ``mask`` (leading axis), ``old`` elsewhere, leaf by leaf."""
    return jax.tree.map(lambda a, b: jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), a, b), new, old)


def _run(split, C, K, S, chunk, states, k_steps_data):
    est = split.estimator
    env, policy, N, P = est.env, est.policy, est.num_episodes, split.num_evaluations
    H, JN = env.max_steps, split.num_evaluations * est.num_episodes  # jobs of one chain-step: (evaluation, episode)
    S = min(S, C * JN)
    noise = tuple(policy.noise_shape)
    NK = int(np.prod(noise, dtype=int))
    k_steps = jax.random.wrap_key_data(k_steps_data)

    def step_key(c, k):  # chain c's key at step k, as sample's chain_keys(fold_in(k_steps, k), C)
        return jax.random.split(jax.random.fold_in(k_steps, k), C)[c]

    def start_step(c, k, state):  # chain c proposes step k: the move and its evaluations
        move = split.propose(step_key(c, k), state)
        thetas, keys, au, ru = split.evaluations(state, move)
        return move, thetas, keys, au, ru

    moves, thetas, eval_keys, au, ru = jax.vmap(start_step, in_axes=(0, None, 0))(jnp.arange(C), 0, states)
    if au is None and not _rows_computable(jax.random.split(eval_keys[0, 0], 3)[1]):
        raise ValueError("the asynchronous engine draws the action uniforms from partitionable threefry keys "
                         "(jax_threefry_partitionable, the default): set it, or use sample")
    c_last = jax.eval_shape(lambda s, m: split.conclude(s, m, _empty(P, N, H)), _take(states, 0), _take(moves, 0))
    out_pos = jnp.zeros((C, K + 1, *states.position.shape[1:]), states.position.dtype)
    out_info = jax.tree.map(lambda x: jnp.zeros((C, K + 1, *x.shape), x.dtype), c_last[1])
    split3 = lambda k: jax.random.split(k, 3)  # noqa: E731  rollout's (reset, act, env) keys

    def job_randomness(c, j, t, keys_, au_):
        """Job (c, j)'s action uniforms and env key at its step t, as rollout draws them."""
        p, e = j // N, j % N
        _, k_act, k_env = split3(keys_[c, p])
        if au_ is not None:  # the proposal's given uniforms
            u = au_[c, e, t].reshape(noise)
        else:
            idx = t.astype(jnp.uint32) * jnp.uint32(N * NK) + (e * NK).astype(jnp.uint32) + jnp.arange(NK, dtype=jnp.uint32)
            u = uniform_at(k_act, idx).reshape(noise)
        k_step = jax.random.split(jax.random.fold_in(k_env, t), N)[e] if env.stochastic else k_env
        return u, k_step

    def job_reset(c, j, ctx):
        keys_, resets_ = ctx
        p, e = j // N, j % N
        if resets_ is not None:
            return env.reset_from_uniforms(resets_[c, e])
        return env.reset(jax.random.split(split3(keys_[c, p])[0], N)[e])

    obs_shape = jax.eval_shape(lambda: job_reset(0, 0, (eval_keys, ru)))
    carry = dict(
        states=states, moves=moves, thetas=thetas, keys=eval_keys, au=au, ru=ru, k=jnp.zeros(C, jnp.int32),
        rewards=jnp.zeros((C + 1, JN, H), jnp.float32), lengths=jnp.zeros((C + 1, JN), jnp.int32),
        term=jnp.zeros((C + 1, JN), bool), trunc=jnp.zeros((C + 1, JN), bool), done=jnp.zeros(C + 1, jnp.int32),
        started=jnp.zeros((C, JN), bool), out_pos=out_pos, out_info=out_info,
        slot_c=jnp.full(S, C, jnp.int32), slot_j=jnp.zeros(S, jnp.int32), t=jnp.zeros(S, jnp.int32),
        obs=jnp.zeros((S, *obs_shape[0].shape), obs_shape[0].dtype),
        env_state=jax.tree.map(lambda x: jnp.zeros((S, *x.shape), x.dtype), obs_shape[1]),
        iters=jnp.int32(0))

    def refill(c, free):
        """Free slots take the pending jobs (chain-major order), reset inside the loop."""
        pending = (~c["started"] & (c["k"] < K)[:, None]).reshape(-1)
        idx = jnp.nonzero(pending, size=S, fill_value=C * JN)[0]
        rank = jnp.cumsum(free) - 1
        job = jnp.where(free, idx[jnp.clip(rank, 0, S - 1)], C * JN)
        takes = free & (job < C * JN)
        cj, jj = jnp.where(takes, job // JN, C), jnp.where(takes, job % JN, 0)
        started = c["started"].reshape(-1).at[jnp.where(takes, job, C * JN)].set(True, mode="drop")
        ctx = (c["keys"], c["ru"])
        obs0, st0 = jax.vmap(lambda cc, j: job_reset(cc, j, ctx))(jnp.where(takes, cj, 0), jj)
        keep = lambda new, old: jnp.where(takes.reshape(takes.shape + (1,) * (new.ndim - 1)), new, old)  # noqa: E731
        free_idle = free & ~takes
        return dict(c, started=started.reshape(C, JN), slot_c=jnp.where(takes, cj, jnp.where(free_idle, C, c["slot_c"])),
                    slot_j=jnp.where(takes, jj, c["slot_j"]), t=jnp.where(takes, 0, c["t"]),
                    obs=keep(obs0, c["obs"]), env_state=jax.tree.map(keep, st0, c["env_state"]))

    M = min(C, max(1, C // 8))  # chains concluded per round: a chain beyond them waits one chunk

    def conclude_ready(c):
        """Up to M chains whose step's episodes are all done: their MH decisions, draws k
        written, and the proposals of step k + 1 with their episodes pending (gathered, batched
        over the M, scattered back; index C is the spare row of the buffers and dropped elsewhere)."""
        ready = _ready(c["done"][:C], JN, c["k"], K)
        idx = jnp.nonzero(ready, size=M, fill_value=C)[0]
        ok, rows = idx < C, jnp.minimum(idx, C - 1)
        episodes = EpisodeResults(c["rewards"][rows].reshape(M, P, N, H), c["lengths"][rows].reshape(M, P, N),
                                  c["term"][rows].reshape(M, P, N), c["trunc"][rows].reshape(M, P, N))
        states, info = jax.vmap(split.conclude)(_take(c["states"], rows), _take(c["moves"], rows), episodes)
        k = c["k"][rows]
        col = jnp.where(ok, k, K)  # column K is a spare
        out_pos = c["out_pos"].at[rows, col].set(states.position)
        out_info = jax.tree.map(lambda buf, v: buf.at[rows, col].set(v), c["out_info"], info)
        fresh = jax.vmap(start_step)(rows, jnp.minimum(k + 1, K - 1), states)  # the last step's proposal never runs
        put = lambda buf, v: jax.tree.map(lambda x, y: x.at[idx].set(y, mode="drop"), buf, v)  # noqa: E731
        olds = (c["moves"], c["thetas"], c["keys"], c["au"], c["ru"])
        move, th, ks, au_, ru_ = (put(old, new) if new is not None else None for new, old in zip(fresh, olds))
        zero = lambda x: x.at[idx].set(jnp.zeros((M, *x.shape[1:]), x.dtype))  # noqa: E731  row C: the spare
        return dict(c, states=put(c["states"], states), out_pos=out_pos, out_info=out_info,
                    k=c["k"].at[idx].add(1, mode="drop"), moves=move, thetas=th, keys=ks, au=au_, ru=ru_,
                    rewards=zero(c["rewards"]), lengths=zero(c["lengths"]), term=zero(c["term"]),
                    trunc=zero(c["trunc"]), done=zero(c["done"]),
                    started=c["started"].at[idx].set(False, mode="drop"))

    def env_step(c, _):
        live = c["slot_c"] < C
        cs, js, t = jnp.where(live, c["slot_c"], 0), c["slot_j"], c["t"]
        u, k_step = jax.vmap(lambda a, b, tt: job_randomness(a, b, tt, c["keys"], c["au"]))(cs, js, t)
        th = c["thetas"][cs, js // N]
        action, _ = jax.vmap(lambda a, o, uu: policy.act(a, o[None], uu[None]))(th, c["obs"], u)
        nobs, nstate, reward, term, trunc = jax.vmap(env.step)(k_step, c["env_state"], action[:, 0])
        row = jnp.where(live, cs, C)
        ended = live & (term | trunc)
        erow = jnp.where(ended, cs, C)
        c = dict(c, rewards=c["rewards"].at[row, js, jnp.minimum(t, H - 1)].set(jnp.where(live, reward, 0.0)),
                 lengths=c["lengths"].at[erow, js].set(t + 1), term=c["term"].at[erow, js].set(term),
                 trunc=c["trunc"].at[erow, js].set(trunc & ~term), done=c["done"].at[erow].add(1),
                 obs=nobs, env_state=nstate, t=t + 1, slot_c=jnp.where(ended, C, c["slot_c"]), iters=c["iters"] + 1)
        return c, None

    def body(c):  # ``chunk`` env steps (a slot that ends idles till the chunk's end), decisions, refills
        c = jax.lax.scan(env_step, c, None, length=chunk)[0]
        c = jax.lax.cond(jnp.any(_ready(c["done"][:C], JN, c["k"], K)), conclude_ready, lambda c: c, c)
        return refill(c, c["slot_c"] == C)

    c = refill(carry, jnp.ones(S, bool))
    c = jax.lax.while_loop(lambda c: jnp.any(c["k"] < K), body, c)
    out_info = jax.tree.map(lambda x: x[:, :K], c["out_info"])
    return c["out_pos"][:, :K], out_info, c["states"], (c["iters"] * S, jnp.sum(out_info.env_steps))


def _empty(P, N, H):
    return EpisodeResults(jnp.zeros((P, N, H), jnp.float32), jnp.ones((P, N), jnp.int32), jnp.zeros((P, N), bool),
                          jnp.zeros((P, N), bool))


__all__ = ["sample_async"]
