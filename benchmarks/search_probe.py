"""Kernels side by side at one env-step budget per chain: the search probe.

    python benchmarks/search_probe.py cartpole --seeds 11 12 --chains 16 \
        --settings mcwm:20:1 pm:5:5 de:20:1 de:5:5

A setting is KERNEL:N:T[:NAME=VALUE...] (kernel, episodes per estimate, temperature, and any
other hyperparameter of the kernel, e.g. de:5:5:jitter=0.05). Every run gets the
env steps of the paper's budget (K MH steps of MCwM with N = 20: ``--budget`` overrides it),
spent through ``sample_budget``; each chain's final policy is scored on 100 fresh episodes.
Prints, per setting and seed: MH steps, acceptance, mean final return, chains solved in mean;
then per setting the solved fraction over all seeds with a 90 % Wilson interval.
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics.behaviour import final_policies
from cameo_mcmc.study.reproduce import wilson


def run(model, kernel: str, n: int, t: float, chains: int, budget: int, seed: int, **extra):
    algo = model.algorithm(kernel, num_episodes=n, temperature=t, **extra)
    t0 = time.perf_counter()
    res = cm.sample_budget(algo, jax.random.key(seed), num_chains=chains, budget=budget * chains, segment=25)
    wall = time.perf_counter() - t0
    finals = final_policies(model, np.asarray(res.positions[:, -1]), jax.random.key(10_000 + seed), 100)
    acc = float(np.mean(np.asarray(res.infos.is_accepted)))
    return dict(steps=res.metadata["num_steps"], env=res.metadata["env_steps"] / chains, acc=acc,
                ret=float(finals["mean_return"].mean()), solved=int(finals["solved_in_mean"].sum()), wall=wall)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", choices=models.NAMES)
    ap.add_argument("--seeds", type=int, nargs="+", default=[11, 12])
    ap.add_argument("--chains", type=int, default=16)
    ap.add_argument("--budget", type=int, default=None, help="env steps per chain (default: the paper's K "
                    "MCwM steps at N = 20, measured by a short MCwM run's steps per MH step)")
    ap.add_argument("--settings", nargs="+", default=["mcwm:20:1", "pm:5:5", "de:20:1", "de:5:5"])
    args = ap.parse_args(argv)
    model = models.get(args.model)
    budget = args.budget or {"cartpole": 1_400_000, "acrobot": 3_000_000}.get(args.model, 1_000_000)
    print(f"{args.model}: {args.chains} chains, {budget:,} env steps per chain, seeds {args.seeds}")
    print(f"{'setting':>22} {'seed':>5} {'MH steps':>8} {'accept':>7} {'final return':>12} {'solved':>7} {'s':>6}")
    totals = {}
    for setting in args.settings:
        kernel, n, t, *more = setting.split(":")
        extra = {k: float(v) for k, v in (m.split("=") for m in more)}
        for seed in args.seeds:
            r = run(model, kernel, int(n), float(t), args.chains, budget, seed, **extra)
            totals.setdefault(setting, []).append(r["solved"])
            print(f"{setting:>22} {seed:>5} {r['steps']:>8} {r['acc']:>7.3f} {r['ret']:>12.1f} "
                  f"{r['solved']:>4}/{args.chains} {r['wall']:>6.0f}", flush=True)
    print("\nsolved fraction over seeds (90 % Wilson interval):")
    for setting, solved in totals.items():
        k, n = sum(solved), args.chains * len(solved)
        _, lo, hi = wilson(k, n)
        print(f"  {setting:>22}: {k}/{n} = {k / n:.0%} [{lo:.0%}, {hi:.0%}]")


if __name__ == "__main__":
    main()
