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


KERNELS = ("mcwm", "pm")


def _run(args: argparse.Namespace) -> int:
    import jax
    import numpy as np

    import cameo_mcmc as cm
    from cameo_mcmc import models

    if args.model not in models.NAMES:
        return _fail(f"unknown model {args.model!r}; choose from {', '.join(models.NAMES)}")
    model = models.get(args.model)
    hyper = {k: getattr(args, k) for k in ("sigma", "temperature", "num_episodes", "gamma")}
    try:
        if args.kernel == "mcwm":
            algorithm = cm.mcwm(model, **hyper)
        else:
            algorithm = cm.mcwm(model, refresh_current=False, **hyper)
        steps = args.steps or model.defaults["num_steps"]
        t0 = time.perf_counter()
        result = cm.sample(algorithm, jax.random.key(args.seed), num_chains=args.chains,
                           num_steps=steps, progress=not args.no_progress)
    except ValueError as e:
        return _fail(str(e))
    wall = time.perf_counter() - t0
    info = result.infos
    evaluate = jax.jit(jax.vmap(lambda th, k: model.evaluate(th, k, 100)))
    final_returns = evaluate(result.final_state.position,
                             jax.random.split(jax.random.key(args.seed + 1), args.chains))
    solved = np.asarray(model.solved(final_returns))
    env_steps = int(np.sum(info.proposal_aux.env_steps) + np.sum(
        np.where(info.num_estimates == 2, info.current_aux.env_steps, 0)))
    print(f"{algorithm.kernel_name} on {model.name}: {args.chains} chains x {steps} steps, "
          f"{env_steps:,} env steps, {wall:.1f} s (compilation included)")
    print(f"hyperparameters: {algorithm.hyperparameters}")
    header = (f"{'chain':>5} {'acceptance':>10} {'retained':>8} {'return (chain)':>14} "
              f"{'return (100 fresh)':>18} {'solved':>6}")
    print(header)
    print("-" * len(header))
    for c in range(args.chains):
        print(f"{c:5d} {float(np.mean(info.is_accepted[c])):10.3f} "
              f"{int(np.sum(info.is_accepted[c])):8d} "
              f"{float(result.final_state.aux.mean_return[c]):14.2f} "
              f"{float(np.mean(final_returns[c])):18.2f} {'yes' if solved[c] else 'no':>6}")
    print(f"solved threshold: mean return >= {model.solved_threshold:g}; "
          f"{int(solved.sum())}/{args.chains} final policies solve {model.name}")
    return 0


def _fail(message: str) -> int:
    print(f"cameo-mcmc: error: {message}", file=sys.stderr)
    return 2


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

    run = sub.add_parser("run", help="sample policies of a model and print a per-chain summary")
    run.add_argument("model", help="cartpole, acrobot, cliff or gridworld")
    run.add_argument("--kernel", choices=KERNELS, default="mcwm",
                     help="mcwm: the paper's Algorithm 1; pm: exact pseudo-marginal (default mcwm)")
    run.add_argument("--chains", type=int, default=4, help="number of chains (default 4)")
    run.add_argument("--steps", type=int, default=None,
                     help="MH steps per chain (default: the model's, e.g. 200 for cartpole)")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--sigma", type=float, default=None, help="proposal scale sigma_p")
    run.add_argument("--temperature", type=float, default=None, help="T in exp(R / T)")
    run.add_argument("--num-episodes", dest="num_episodes", type=int, default=None, help="N")
    run.add_argument("--gamma", type=float, default=None, help="discount factor")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.set_defaults(func=_run)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    for name in ("chains", "episodes", "steps"):
        value = getattr(args, name, 1)
        if value is not None and value < 1:
            return _fail(f"--{name} must be >= 1")
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
