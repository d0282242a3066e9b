"""Env-steps/s of batched CartPole rollouts at 1,000 and 10,000 chains (the GPU figure).

Each chain has its own theta (a balancing controller plus noise, so every episode runs the
500 steps) and runs 20 episodes: ``jit(vmap(rollout))`` on the default device, summed to
one number on the device so the transfer is not timed. Prints the backend; the goal,
>= 1e8 CartPole steps/s, is for one GPU (a 2-core CPU reaches ~1e7).

    python benchmarks/throughput.py [--quick] [--chains 1000 10000] [--summary FILE]
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc.episodes.controllers import cartpole_balancer
from summary import record


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="one timed repetition")
    ap.add_argument("--chains", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--summary", help="append the headline figures to this file (cameo-mcmc bench)")
    args = ap.parse_args(argv)
    reps = 1 if args.quick else 3
    env = cm.envs.make("cartpole")
    policy = cm.MLPPolicy.for_env(env)
    base = cartpole_balancer(policy, gain=2.0)
    dev = jax.devices()[0]
    print(f"jax {jax.__version__}, backend {jax.default_backend()} ({dev.device_kind}); "
          f"{args.episodes} balancing episodes per chain, median of {reps}")
    run = jax.jit(lambda th, k: jax.vmap(lambda t, kk: cm.rollout(env, policy, t, kk, args.episodes).lengths.sum())(th, k).sum())
    for chains in args.chains:
        thetas = jnp.asarray(base + 0.01 * np.random.default_rng(0).standard_normal((chains, base.size)), jnp.float32)
        keys = jax.random.split(jax.random.key(0), chains)
        steps = int(run(thetas, keys))  # compile
        ts = []
        for r in range(reps):
            keys = jax.random.split(jax.random.key(r + 1), chains)
            t0 = time.perf_counter()
            steps = int(jax.block_until_ready(run(thetas, keys)))
            ts.append(time.perf_counter() - t0)
        t = float(np.median(ts))
        print(f"{chains:7d} chains: {steps / t:10.3g} env-steps/s ({steps} steps in {t:.3f} s)", flush=True)
        record(args.summary, f"rollouts cartpole {chains} chains x {args.episodes}: env-steps/s", steps / t,
               unit="st/s", goal=">= 1e8 on one GPU" if jax.default_backend() == "gpu" else
               f"(GPU goal 1e8; this is {jax.default_backend()})")


if __name__ == "__main__":
    main()
