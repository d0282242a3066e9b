"""The per-step overhead levers of the rollout loop, and where its time goes.

``rollout``'s inner step at 8 chains x 20 CartPole episodes costs ~14 us per loop iteration
for 160 env steps, ~85 ns per env step for ~250 FLOPs (env and policy). This script times, side
by side and interleaved (median of 15), the library's rollout against variants of its loop:
  copy        the same loop, rewritten here with the action uniforms drawn for all steps up
              front (the library before 2026-12-15, and the variants' baseline; the library
              now computes each chunk's rows in the chunk, the same draws)
  muls        policy forward as broadcast-multiply-sums over the flat [chains, episodes] batch
              instead of vmapped dots (no XNNPACK call per layer)
  two         two-action sampling by a sigmoid instead of softmax + cumsum + take
  flags       terminated/truncated carried in the loop instead of stored per step
  packed      the per-step float outputs written as one array (one dynamic-update-slice)
  all4        all four; and scan unrolling (unroll 2 and 5)
  soa         CartPole's state as 4 arrays [chains, episodes] and the policy written out
              over them (structure of arrays; CartPole-specific code, not in the library)
then the time per loop iteration against the batch (chains x 20 episodes), which says
whether a fixed cost per iteration (op dispatch) or the per-env-step code dominates. Measured
here (2026-12-15): 5.0, 13.6, 115 and 771 us per iteration at 20, 160, 1280 and 5120
episodes, i.e. ~85 ns per env step from 160 episodes up: the per-element code of the step,
not a fixed overhead. Every lever inside the generic step was within -20 % / +10 % of the
library; only the CartPole-specific structure of arrays paid on 500-step episodes: 1.28x and
1.40x at 8 x 20 (two runs), 1.26x at 64 x 20, 1.04x on prior-draw episodes. On prior-draw
episodes (~17 steps) the fixed costs of a call dominate; drawing the uniforms chunk by chunk
is what paid there (the prior-draw table: library against copy, 8 x 40 episodes). Every
variant's episodes are checked equal to the library's.

    python benchmarks/rollout_levers.py
"""

from __future__ import annotations


import jax
import jax.numpy as jnp
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.episodes.rollout import _uniforms, Trajectories
from cameo_mcmc.episodes.controllers import cartpole_balancer
from timing import interleaved



def make(env, policy, E, C=50, muls=False, two=False, carry_flags=False, packed=False, unroll=1):
    """The library's loop (rollout._rollout_chains, no active/given-uniform options) with levers."""
    H = env.max_steps
    def f(thetas, keys):
        B = thetas.shape[0]
        n_chunks = -(-H // C)
        split3 = jax.vmap(lambda k: jax.random.split(k, 3))(keys)
        k_reset, k_act = split3[:, 0], split3[:, 1]
        reset_keys = jax.vmap(lambda k: jax.random.split(k, E))(k_reset)
        obs0, state0 = jax.vmap(jax.vmap(env.reset))(reset_keys)
        step = jax.vmap(jax.vmap(env.step))
        layers = policy.unflatten(thetas)
        def logits_of(obs):
            if muls:
                h = obs
                for k, (W, b) in enumerate(layers):
                    h = jnp.sum(h[..., :, None] * W[:, None, :, :], axis=-2) + b[:, None, :]
                    if k < len(layers) - 1:
                        h = jnp.maximum(h, 0.0)
                return h
            return jax.vmap(policy.logits)(thetas, obs)
        k_env = jnp.broadcast_to(split3[:, 2][:, None], (B, E))
        def one_step(carry, u):
            state, obs, done, term_acc, trunc_acc = carry
            lg = logits_of(obs)
            if two:
                d = lg[..., 1] - lg[..., 0]
                action = (u > jax.nn.sigmoid(-d)).astype(jnp.int32)
                logp = jax.nn.log_sigmoid(jnp.where(action == 1, d, -d))
            else:
                logp_all = jax.nn.log_softmax(lg, axis=-1)
                cdf = jnp.cumsum(jnp.exp(logp_all), axis=-1)
                action = jnp.sum(u[..., None] > cdf[..., :-1], axis=-1).astype(jnp.int32)
                logp = jnp.take_along_axis(logp_all, action[..., None], axis=-1)[..., 0]
            nobs, nstate, reward, term, trunc = step(k_env, state, action)
            valid = ~done
            keep = lambda new, old: jnp.where(valid.reshape(valid.shape + (1,) * (new.ndim - 2)), new, old)
            a_out, r_out, l_out = jnp.where(valid, action, 0), jnp.where(valid, reward, 0.0), jnp.where(valid, logp, 0.0)
            if packed:
                out = (jnp.concatenate([obs, r_out[..., None], l_out[..., None], a_out[..., None].astype(jnp.float32),
                                        valid[..., None].astype(jnp.float32)], -1),)
            else:
                out = (obs, a_out, r_out, l_out, valid)
            if carry_flags:
                term_acc = term_acc | (valid & term)
                trunc_acc = trunc_acc | (valid & trunc & ~term)
            else:
                out = out + (valid & term, valid & trunc & ~term)
            state = jax.tree.map(keep, nstate, state)
            obs = keep(nobs, obs)
            return (state, obs, done | term | trunc, term_acc, trunc_acc), out
        uniforms = jax.vmap(lambda k: _uniforms(k, E, H, C))(k_act)
        uniforms = jnp.moveaxis(uniforms, 2, 0)
        def run_chunk(inner, i):
            u = jax.lax.dynamic_slice_in_dim(uniforms, i * C, C, axis=0)
            return jax.lax.scan(one_step, inner, u, unroll=unroll)
        z = jnp.zeros((B, E), bool)
        init = (state0, obs0, z, z, z)
        out_shapes = jax.eval_shape(run_chunk, init, 0)[1]
        def skip(inner, i):
            return inner, jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), out_shapes)
        def chunk(inner, i):
            return jax.lax.cond(jnp.all(inner[2]), skip, run_chunk, inner, i)
        (_, final_obs, _, ta, tr), outs = jax.lax.scan(chunk, init, jnp.arange(n_chunks))
        bufs = tuple(x.reshape(n_chunks * C, *x.shape[2:]) for x in outs)
        if packed:
            p = jnp.moveaxis(bufs[0][:H], 0, 2)
            obs, rewards, log_probs = p[..., :4], p[..., 4], p[..., 5]
            actions, mask = p[..., 6].astype(jnp.int32), p[..., 7] > 0.5
        else:
            obs, actions, rewards, log_probs, mask = (jnp.moveaxis(b[:H], 0, 2) for b in bufs[:5])
        if carry_flags:
            terminated, truncated = ta, tr
        else:
            terminated, truncated = bufs[-2].any(0), bufs[-1].any(0)
        obs = jnp.where(mask[..., None], obs, final_obs[:, :, None, :])
        return Trajectories(obs, actions, rewards, log_probs, mask, terminated, truncated, final_obs)
    return jax.jit(f)



def make_soa(env, policy, E, C=50):
    """CartPole only: the state as 4 arrays [chains, episodes] (structure of arrays) and the
    8-unit policy written out over them, instead of vmapped per-env code on [.., 4] rows."""
    H = env.max_steps
    def f(thetas, keys):
        B = thetas.shape[0]
        n_chunks = -(-H // C)
        split3 = jax.vmap(lambda k: jax.random.split(k, 3))(keys)
        reset_keys = jax.vmap(lambda k: jax.random.split(k, E))(split3[:, 0])
        obs0, state0 = jax.vmap(jax.vmap(env.reset))(reset_keys)
        (W1, b1), (W2, b2) = policy.unflatten(thetas)  # [B, 4, 8], [B, 8], [B, 8, 2], [B, 2]
        e = env
        tm = e.masspole + e.masscart
        pml = e.masspole * e.length
        def one_step(carry, u):
            (x, xd, th, thd), t, done = carry
            obs = (x, xd, th, thd)
            h = [jnp.maximum(b1[:, j, None] + sum(obs[o] * W1[:, o, j, None] for o in range(4)), 0.0) for j in range(W1.shape[-1])]
            l0 = b2[:, 0, None] + sum(h[j] * W2[:, j, 0, None] for j in range(W1.shape[-1]))
            l1 = b2[:, 1, None] + sum(h[j] * W2[:, j, 1, None] for j in range(W1.shape[-1]))
            d = l1 - l0
            a = u > jax.nn.sigmoid(-d)
            logp = jax.nn.log_sigmoid(jnp.where(a, d, -d))
            force = jnp.where(a, e.force_mag, -e.force_mag)
            c, s = jnp.cos(th), jnp.sin(th)
            temp = (force + pml * thd**2 * s) / tm
            tha = (e.gravity * s - c * temp) / (e.length * (4.0 / 3.0 - e.masspole * c**2 / tm))
            xa = temp - pml * tha * c / tm
            nx, nxd, nth, nthd = x + e.tau * xd, xd + e.tau * xa, th + e.tau * thd, thd + e.tau * tha
            term = (nx < -e.x_threshold) | (nx > e.x_threshold) | (nth < -e.theta_threshold_radians) | (nth > e.theta_threshold_radians)
            t1 = t + 1
            trunc = t1 >= e.max_steps
            valid = ~done
            keep = lambda n, o: jnp.where(valid, n, o)
            out = (jnp.stack(obs, -1), jnp.where(valid, a.astype(jnp.int32), 0), jnp.where(valid, 1.0, 0.0),
                   jnp.where(valid, logp, 0.0), valid, valid & term, valid & trunc & ~term)
            new = (keep(nx, x), keep(nxd, xd), keep(nth, th), keep(nthd, thd))
            return (new, keep(t1, t), done | term | trunc), out
        u_all = jnp.moveaxis(jax.vmap(lambda k: _uniforms(k, E, H, C))(split3[:, 1]), 2, 0)
        def run_chunk(inner, i):
            return jax.lax.scan(one_step, inner, jax.lax.dynamic_slice_in_dim(u_all, i * C, C, axis=0))
        init = (tuple(state0.physics[..., i] for i in range(4)), state0.time, jnp.zeros((B, E), bool))
        shapes = jax.eval_shape(run_chunk, init, 0)[1]
        def chunk(inner, i):
            return jax.lax.cond(jnp.all(inner[2]), lambda a, b: (a, jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), shapes)), run_chunk, inner, i)
        (ph, _, _), outs = jax.lax.scan(chunk, init, jnp.arange(n_chunks))
        bufs = tuple(x.reshape(n_chunks * C, *x.shape[2:]) for x in outs)
        return tuple(jnp.moveaxis(b[:H], 0, 2) for b in bufs[:5])
    return jax.jit(f)


def timed(fns, args, reps=15):
    return interleaved({k: (lambda f=f: f(*args)) for k, f in fns.items()}, reps)


def main():
    model = models.get("cartpole")
    env, policy = model.env, model.policy
    B, E = 8, 20
    base = cartpole_balancer(policy, gain=2.0)
    ths = {"balancing": jnp.asarray(base + 0.01 * np.random.default_rng(0).standard_normal((B, base.size)), jnp.float32),
           "prior": jax.vmap(policy.init)(jax.random.split(jax.random.key(5), B))}
    keys = jax.random.split(jax.random.key(1), B)
    library = jax.jit(jax.vmap(lambda th, k: cm.rollout(env, policy, th, k, E)))
    variants = {"library": library, "copy": make(env, policy, E), "muls": make(env, policy, E, muls=True),
                "two": make(env, policy, E, two=True), "flags": make(env, policy, E, carry_flags=True),
                "packed": make(env, policy, E, packed=True),
                "all4": make(env, policy, E, muls=True, two=True, carry_flags=True, packed=True),
                "unroll 2": make(env, policy, E, unroll=2), "unroll 5": make(env, policy, E, unroll=5)}
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}; cartpole {B} chains x {E} episodes")
    for where, th in ths.items():
        ref = library(th, keys)
        for name, fn in variants.items():
            for a, b in zip(fn(th, keys), ref):
                assert np.allclose(np.asarray(a, float), np.asarray(b, float), atol=1e-5), (name, where)
        soa = make_soa(env, policy, E)
        assert bool(jnp.all(soa(th, keys)[1] == ref.actions)), where
        t = timed({**variants, "soa": soa}, (th, keys))
        print(f"{where}: " + ", ".join(f"{k} {v * 1e3:.2f} ms ({t['library'] / v:.2f}x)" for k, v in t.items()))
    print("8 chains x 40 episodes (an MCwM step's 2N), only the returns kept (as in a kernel step), ms:")
    E2 = 2 * E
    library2 = jax.jit(jax.vmap(lambda t, k: cm.rollout(env, policy, t, k, E2).returns()))
    copy2 = make(env, policy, E2)
    upfront2 = jax.jit(lambda t, k: copy2(t, k).returns())
    for where, th in ths.items():
        t = timed({"library (rows per chunk)": library2, "copy (uniforms up front)": upfront2}, (th, keys))
        print(f"  {where}: " + ", ".join(f"{k} {v * 1e3:.2f}" for k, v in t.items())
              + f"; copy / library {t['copy (uniforms up front)'] / t['library (rows per chunk)']:.2f}")
    print("time per loop iteration (balancing, 500 iterations) against the batch:")
    for chains in (1, 8, 64, 256):
        th = jnp.asarray(base + 0.01 * np.random.default_rng(0).standard_normal((chains, base.size)), jnp.float32)
        k = jax.random.split(jax.random.key(1), chains)
        t = timed({"library": library}, (th, k), reps=7)["library"]
        print(f"  {chains * E:6d} episodes: {t / env.max_steps * 1e6:7.1f} us per iteration, "
              f"{chains * E * env.max_steps / t:9.3g} env-steps/s")


if __name__ == "__main__":
    main()
