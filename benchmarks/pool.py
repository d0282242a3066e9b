"""The slot pool against the lock-step rollout: utilization and wall time of one evaluation.

    python benchmarks/pool.py --models cliff acrobot --chains 4 64 --slots 8 16 32 64 128 [--summary FILE]

For each model and chain count: C policies (a short default run's final points plus N(0, 0.5^2)
proposals, as a step evaluates them), each with the model's N episodes, run by
``vmap(rollout)`` (lock-step, its chunked early exit) and by ``pool_rollout_batch`` at each slot
count, on the same keys: the episodes are checked equal, and printed are the utilization
(valid env steps / slot-steps computed: the lock-step batch computes every episode's slot up to
the chunk where the longest ends) and the median wall time of 5 evaluations (other keys, after
a compiling one), both engines side by side in one run. MH chains on the engines:
``benchmarks/engines.py``.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.episodes.pool import pool_rollout_batch
from cameo_mcmc.episodes.rollout import default_chunk_size, rollout
from summary import record


def policies(model, chains: int, seed: int) -> jnp.ndarray:
    run = cm.sample(cm.mcwm(model, refresh_current=False), jax.random.key(seed), num_chains=min(chains, 4),
                    num_steps=200, progress=False)
    base = np.asarray(run.final_state.position)
    base = base[np.arange(chains) % len(base)]
    return jnp.asarray(base + 0.5 * np.asarray(jax.random.normal(jax.random.key(seed + 1), base.shape)))


def timed(fn, *args, repeats=5):
    walls = []
    for i in range(repeats + 1):
        a = [args[0], jax.random.split(jax.random.key(100 + i), args[0].shape[0])]
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*a))
        walls.append(time.perf_counter() - t0)
    return out, float(np.median(walls[1:]))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", nargs="+", default=["cliff", "acrobot"])
    ap.add_argument("--chains", nargs="+", type=int, default=[4, 64])
    ap.add_argument("--slots", nargs="+", type=int, default=[8, 16, 32, 64, 128])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="slot counts 16 and 32 only")
    ap.add_argument("--summary", help="append the headline figures to this file (cameo-mcmc bench)")
    args = ap.parse_args(argv)
    if args.quick:
        args.slots = [16, 32]
    print(f"{'model':>10} {'chains':>6} {'engine':>12} {'utilization':>11} {'ms':>8} {'speed-up':>8} equal")
    for name in args.models:
        model = models.get(name)
        env, pol, E = model.env, model.policy, model.defaults["num_episodes"]
        C_chunk = default_chunk_size(env)
        lock = jax.jit(jax.vmap(lambda th, k: rollout(env, pol, th, k, E)))
        for chains in args.chains:
            thetas = policies(model, chains, args.seed)
            traj, wall = timed(lock, thetas, None)
            lengths = np.asarray(traj.lengths)
            computed = -(-lengths.max() // C_chunk) * C_chunk * lengths.size  # chunks up to the longest episode
            print(f"{name:>10} {chains:>6} {'lock-step':>12} {lengths.sum() / computed:>11.2f} {wall * 1e3:>8.1f} "
                  f"{1.0:>8.2f}", flush=True)
            best = None
            for slots in args.slots:
                if slots > chains * E:
                    continue
                fn = lambda th, k, s=slots: pool_rollout_batch(env, pol, th, k, E, num_slots=s)  # noqa: E731 (jitted inside)
                (out, stats), pwall = timed(fn, thetas, None)
                equal = bool(jnp.array_equal(out.rewards, traj.rewards) and jnp.array_equal(out.lengths, traj.lengths))
                print(f"{name:>10} {chains:>6} {f'pool {slots}':>12} {float(stats.utilization):>11.2f} "
                      f"{pwall * 1e3:>8.1f} {wall / pwall:>8.2f} {equal}", flush=True)
                if best is None or pwall < best[1]:
                    best = (slots, pwall, float(stats.utilization))
            if best is not None:
                what = f"episodes {name} {chains}x{E}"
                record(args.summary, f"{what}: utilization, lock-step", lengths.sum() / computed, "ratio")
                record(args.summary, f"{what}: utilization, pool {best[0]}", best[2], "ratio", ">= 0.8")
                record(args.summary, f"{what}: pool {best[0]} / lock-step speed", wall / best[1])


if __name__ == "__main__":
    main()
