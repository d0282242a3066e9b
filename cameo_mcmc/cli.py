"""The ``cameo-mcmc`` command line."""

from __future__ import annotations

import argparse
import sys
import time


def _demo(args: argparse.Namespace) -> int:
    import jax
    import numpy as np

    import cameo_mcmc as cm

    print(f"Random policies (theta ~ N(0, I)), {args.chains} x {args.episodes} episodes per env, "
          f"jax {jax.__version__} on {jax.devices()[0].platform}")
    header = f"{'env':10} {'episodes':>8} {'mean return':>12} {'mean length':>12} {'env-steps/s':>12}"
    print(header)
    print("-" * len(header))
    for name in cm.envs.NAMES:
        env = cm.envs.make(name)
        policy = cm.MLPPolicy.for_env(env)
        thetas = jax.vmap(policy.init)(jax.random.split(jax.random.key(args.seed), args.chains))
        run = jax.jit(jax.vmap(lambda th, k: cm.rollout(env, policy, th, k, args.episodes)))
        keys = jax.random.split(jax.random.key(args.seed + 1), args.chains)
        jax.block_until_ready(run(thetas, keys))  # compile
        t0 = time.perf_counter()
        tr = jax.block_until_ready(run(thetas, keys))
        dt = time.perf_counter() - t0
        steps = int(tr.mask.sum())
        print(f"{name:10} {args.chains * args.episodes:8d} {float(np.mean(tr.returns())):12.2f} "
              f"{steps / (args.chains * args.episodes):12.1f} {steps / dt:12.3g}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="cameo-mcmc",
        description="Sample many optimal RL policies with Metropolis-Hastings (CAMEO).",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="roll out random policies on the four environments")
    demo.add_argument("--chains", type=int, default=8, help="policies per env (default 8)")
    demo.add_argument("--episodes", type=int, default=20, help="episodes per policy (default 20)")
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(func=_demo)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    for name in ("chains", "episodes"):
        if getattr(args, name, 1) < 1:
            print(f"cameo-mcmc: error: --{name} must be >= 1", file=sys.stderr)
            return 2
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
