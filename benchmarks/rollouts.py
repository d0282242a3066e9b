"""Env-steps/s of the JAX rollouts against gymnasium driven the way the paper's authors would.

References, same MLP policy in numpy, same number of episodes, measured in this run:
  loop  one gymnasium env, a plain Python loop, one episode after another;
  sync  gymnasium.vector.SyncVectorEnv(20), the 20 episodes of a chain side by side.
JAX: ``jit(vmap(rollout))`` over chains, each chain with its own theta.

    python benchmarks/rollouts.py            # cartpole and acrobot, 1x20 and 8x20
    python benchmarks/rollouts.py --quick    # fewer repetitions

The JAX column uses one CPU device; "jax x2" also shards the chains over two virtual CPU
devices (XLA runs these small kernels on one thread, so a second core only helps through a
second device). That column is only measured when this script sets the XLA flag itself,
i.e. when XLA_FLAGS is not already set.

Cartpole uses a balancing controller (every episode 500 steps); acrobot uses prior draws
of theta, whose episodes run to the 500-step limit too. A last table shows what the early
exit buys on short (prior-draw) CartPole episodes.
"""

from __future__ import annotations

import argparse
import os
import time

if "XLA_FLAGS" not in os.environ:  # must happen before jax is imported
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc.episodes.controllers import cartpole_balancer
from summary import record

GYM_IDS = {"cartpole": "CartPole-v1", "acrobot": "Acrobot-v1"}


def chain_thetas(name, policy, chains, seed=0):
    rng = np.random.default_rng(seed)
    if name == "cartpole":
        base = cartpole_balancer(policy, gain=2.0)
        return (base + 0.01 * rng.standard_normal((chains, base.size))).astype(np.float32)
    return np.asarray(jax.vmap(policy.init)(jax.random.split(jax.random.key(seed), chains)))


def sample_actions(logits, rng):
    p = np.exp(logits - logits.max(-1, keepdims=True))
    p /= p.sum(-1, keepdims=True)
    u = rng.random(p.shape[:-1] + (1,))
    return np.minimum((u > np.cumsum(p, -1)[..., :-1]).sum(-1), p.shape[-1] - 1)


def gym_loop(name, policy, thetas, episodes, seed=0):
    env = gym.make(GYM_IDS[name])
    rng = np.random.default_rng(seed)
    steps = 0
    t0 = time.perf_counter()
    for th in thetas:
        for e in range(episodes):
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
            done = False
            while not done:
                a = int(sample_actions(policy.numpy_logits(th, obs), rng))
                obs, r, term, trunc, _ = env.step(a)
                steps += 1
                done = term or trunc
    return steps, time.perf_counter() - t0


def gym_sync(name, policy, thetas, episodes, seed=0):
    """SyncVectorEnv with one sub-env per episode; count each sub-env's first episode."""
    envs = gym.vector.SyncVectorEnv([lambda: gym.make(GYM_IDS[name])] * episodes)
    rng = np.random.default_rng(seed)
    steps = 0
    t0 = time.perf_counter()
    for th in thetas:
        obs, _ = envs.reset(seed=int(rng.integers(2**31)))
        alive = np.ones(episodes, bool)
        while alive.any():
            a = sample_actions(policy.numpy_logits(th, obs), rng)
            obs, r, term, trunc, _ = envs.step(a)
            steps += int(alive.sum())
            alive &= ~(term | trunc)
    envs.close()
    return steps, time.perf_counter() - t0


def jax_rollouts(env, policy, thetas, episodes, reps, chunk_size=None, devices=1):
    """Median wall time of jit(vmap(rollout)) over chains; ``devices`` > 1 shards the chains."""
    run = jax.vmap(lambda th, k: cm.rollout(env, policy, th, k, episodes, chunk_size=chunk_size))
    place = jnp.asarray
    if devices > 1:
        from jax.sharding import NamedSharding
        from jax.sharding import PartitionSpec as P

        mesh = jax.make_mesh((devices,), ("chain",), devices=jax.devices()[:devices])
        run = jax.shard_map(run, mesh=mesh, in_specs=P("chain"), out_specs=P("chain"), check_vma=False)
        place = lambda x: jax.device_put(x, NamedSharding(mesh, P("chain")))  # noqa: E731
    run = jax.jit(run)
    thetas = place(thetas)
    keys = place(jax.random.split(jax.random.key(0), len(thetas)))
    jax.block_until_ready(run(thetas, keys))  # compile
    times, steps = [], 0
    for r in range(reps):
        keys = place(jax.random.split(jax.random.key(r + 1), len(thetas)))
        t0 = time.perf_counter()
        tr = jax.block_until_ready(run(thetas, keys))
        times.append(time.perf_counter() - t0)
        steps = int(tr.mask.sum())
    return steps, float(np.median(times))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="1 gymnasium repetition, 3 JAX ones")
    ap.add_argument("--envs", nargs="+", default=["cartpole", "acrobot"], choices=list(GYM_IDS))
    ap.add_argument("--summary", help="append the headline figures to this file (cameo-mcmc bench)")
    args = ap.parse_args(argv)
    reps = 3 if args.quick else 7
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}, {len(jax.devices())} device(s); "
          f"JAX figures are medians of {reps} runs")
    two = len(jax.devices()) >= 2
    header = (f"{'env':9} {'chains x eps':>12} {'loop st/s':>10} {'sync st/s':>10} {'jax st/s':>10} "
              f"{'jax/loop':>8} {'jax/sync':>8} {'jax x2 st/s':>11} {'x2/loop':>8} {'x2/sync':>8}")
    print(header)
    print("-" * len(header))
    rows = []
    for name in args.envs:
        env = cm.envs.make(name)
        policy = cm.MLPPolicy.for_env(env)
        for chains in (1, 8):
            thetas = chain_thetas(name, policy, chains)
            s_loop, t_loop = gym_loop(name, policy, thetas, 20)
            s_sync, t_sync = gym_sync(name, policy, thetas, 20)
            s_jax, t_jax = jax_rollouts(env, policy, thetas, 20, reps)
            loop, sync, jx = s_loop / t_loop, s_sync / t_sync, s_jax / t_jax
            x2 = float("nan")
            if two and chains % 2 == 0:
                s2, t2 = jax_rollouts(env, policy, thetas, 20, reps, devices=2)
                x2 = s2 / t2
            rows.append((name, chains, loop, sync, jx, x2))
            print(f"{name:9} {f'{chains} x 20':>12} {loop:10.3g} {sync:10.3g} {jx:10.3g} "
                  f"{jx / loop:8.0f} {jx / sync:8.0f} {x2:11.3g} {x2 / loop:8.0f} {x2 / sync:8.0f}"
                  f"   (mean episode {s_jax / (chains * 20):.0f} steps)")
            if chains == 8:
                record(args.summary, f"rollouts {name} 8x20: jax / gymnasium loop", jx / loop,
                       goal=">= 500x" if name == "cartpole" else "")
                record(args.summary, f"rollouts {name} 8x20: jax / SyncVectorEnv", jx / sync,
                       goal=">= 200x" if name == "cartpole" else "")
                if two:
                    record(args.summary, f"rollouts {name} 8x20 over 2 devices: / loop", x2 / loop)

    print("\nEarly exit on prior-draw CartPole thetas (short episodes), 8 chains x 20 episodes:")
    env = cm.envs.make("cartpole")
    policy = cm.MLPPolicy.for_env(env)
    thetas = np.asarray(jax.vmap(policy.init)(jax.random.split(jax.random.key(3), 8)))
    for label, chunk in (("fixed 500-step scan", env.max_steps), ("early exit, chunks of 50 (default)", None),
                         ("early exit, chunks of 10", 10)):
        s, t = jax_rollouts(env, policy, thetas, 20, reps, chunk_size=chunk)
        print(f"  {label:26} {t * 1e3:8.2f} ms per call  ({s} valid steps)")
    return rows


if __name__ == "__main__":
    main()
