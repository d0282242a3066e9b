"""Brax tasks sampled through the adapter (the ``brax`` extra): the exact pseudo-marginal chain
(or any kernel) on the clipped Gaussian MLP, then each chain's final policy on fresh episodes,
stochastic and mean action, over seeds.

    python benchmarks/brax_tasks.py inverted_pendulum --backend positional --chains 4 --steps 150 --seeds 31 32 33 34
    # tempered SMC (--chains populations; --set its hyperparameters), the model's default kernel
    # beside it at the same env steps (--baseline)
    python benchmarks/brax_tasks.py inverted_pendulum --backend positional --max-steps 200 --threshold 190 \
        --kernel smc --chains 1 --set num_particles=32 --episodes 2 --set num_moves=3 --baseline
    # a GPU (prepared, not yet run here): the larger tasks at scale
    python benchmarks/brax_tasks.py ant --threshold 3000 --chains 64 --steps 500 --episodes 2 --seeds 31 32 33 34

Prints, per seed, the env steps, wall time and env steps a second (compilation included, then
the second run of the same program; SMC: its one run), and the final policies' (SMC: the final
particles') mean return on ``--eval`` episodes (stochastic and mean action). Brax on this 2-core CPU runs 7k-57k env steps a second
(docs/continuous.md): keep CPU runs small.
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics.behaviour import final_policies
from cameo_mcmc.study.statistics import mean_interval


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("task")
    ap.add_argument("--backend", default=None, help="Brax's pipeline: generalized, positional, spring, mjx")
    ap.add_argument("--threshold", type=float, default=None, help="the solved threshold (inverted_pendulum: 950)")
    ap.add_argument("--max-steps", type=int, default=1000)
    ap.add_argument("--kernel", default="pm")
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--episodes", type=int, default=None, help="N (default the model's, 10)")
    ap.add_argument("--temperature", type=float, default=None)
    ap.add_argument("--eval", type=int, default=20, help="fresh episodes per final policy")
    ap.add_argument("--seeds", type=int, nargs="+", default=[31, 32, 33, 34])
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="another hyperparameter")
    ap.add_argument("--baseline", action="store_true",
                    help="also the model's default kernel at the run's env steps (sample_budget), 4 chains")
    args = ap.parse_args(argv)
    from smc_study import parse_set

    params = dict(max_steps=args.max_steps, **({} if args.backend is None else dict(backend=args.backend)))
    model = models.get(f"brax:{args.task}", solved_threshold=args.threshold, **params)
    hyper = {k: v for k, v in dict(num_episodes=args.episodes, temperature=args.temperature).items() if v is not None}
    hyper.update(parse_set(args.set))
    algo = model.algorithm(args.kernel, **hyper)
    print(f"{model.name} ({params}), {args.kernel} {hyper or ''}, {args.chains} chains x {args.steps} steps, "
          f"policy {model.policy.describe()}, jax {jax.__version__} on {jax.devices()[0].platform}")
    print(f"{'seed':>5} {'env steps':>11} {'s (1st)':>8} {'s (2nd)':>8} {'steps/s':>9} {'stoch. ret':>10} "
          f"{'mean-act ret':>12} {'solved':>6}")
    sto, mean, base = [], [], []
    for seed in args.seeds:
        thetas, env, first, second = _run(algo, seed, args)
        final = final_policies(model, thetas, jax.random.key(10**6 + seed), args.eval)
        sto.append(final["mean_return"].mean())
        mean.append(final["mean_action_return"].mean())
        line = (f"{seed:>5} {env:>11,} {first:>8.1f} {second:>8.1f} {env / second:>9.3g} {sto[-1]:>10.1f} "
                f"{mean[-1]:>12.1f} {int(final['mean_action_solved'].sum())}/{len(final)}")
        if args.baseline:
            default = model.algorithm(None)
            r = cm.sample_budget(default, jax.random.key(seed), num_chains=4, budget=env)  # as the CLI runs it
            other = final_policies(model, np.asarray(r.final_state.position), jax.random.key(10**6 + seed), args.eval)
            base.append(other["mean_action_return"].mean())
            line += (f" | {default.kernel_name} at {int(r.metadata['env_steps']):,}: mean-action return {base[-1]:.1f}, "
                     f"solved {int(other['mean_action_solved'].sum())}/{len(other)}")
        print(line, flush=True)
    if base:
        m, lo, hi = mean_interval(base)
        print(f"the default kernel's final mean-action return, mean over seeds (90 % t interval): {m:.1f} [{lo:.1f}, {hi:.1f}]")
    for name, v in (("stochastic", sto), ("mean action", mean)):
        m, lo, hi = mean_interval(v)
        print(f"final {name} return, mean over seeds (90 % t interval): {m:.1f} [{lo:.1f}, {hi:.1f}]")


def _run(algo, seed: int, args):
    """(final policies [n, D], env steps, s of the first run, s of the second); SMC runs once."""
    t0 = time.perf_counter()
    if algo.kernel_name == "smc":
        res = cm.sample_smc(algo, jax.random.key(seed), num_populations=args.chains, progress=False)
        wall = time.perf_counter() - t0
        return np.asarray(res.positions).reshape(-1, np.shape(res.positions)[-1]), int(res.env_steps.sum()), wall, wall
    res = cm.sample(algo, jax.random.key(seed), num_chains=args.chains, num_steps=args.steps, progress=False)
    jax.block_until_ready(res.positions)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(cm.sample(algo, jax.random.key(seed), num_chains=args.chains, num_steps=args.steps,
                                    progress=False).positions)
    return (np.asarray(res.final_state.position), int(np.asarray(res.infos.env_steps).sum()), first,
            time.perf_counter() - t0)


if __name__ == "__main__":
    main()
