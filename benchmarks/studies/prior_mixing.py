"""Is the cliff's target proper? The main job under its flat prior and under proper ones.

    python benchmarks/prior_mixing.py --priors flat normal:5 normal:10 --seeds 31 32 33 34 35 36 37 38

``cameo-mcmc run cliff`` (the model's default kernel, 4 chains x the model's num_steps) with
``models.get("cliff", prior=P)``. With the flat prior, f(theta) ∝ E[exp(G / T)] is bounded below
by a positive number on all of R^D: it does not integrate, and the chains are transient (their
norm grows without bound: the softmax saturates, each chain's policy freezes on its path). Per
run: the chains' mean parameter norm at the quarter, half and end of the run, R-hat of
mean_return over the retained draws (ArviZ), chains solved on 100 fresh episodes
(``chain_finals``) and whether every chain ends at the goal. Then per prior over seeds: R-hat <=
1.1 in how many, >= 3 of 4 solved in how many, all 4 in how many.

On the gridworld (``--model gridworld --chains 8``) each run also gives the share of the retained
policies (the late half, ``behaviour_summary``) solved on 100 fresh episodes and how many of the
shortest goal paths their greedy paths cover; then per prior over seeds: late draws solved >= 75 %
in how many runs, >= 6 of the shortest paths in how many.
"""

from __future__ import annotations

import argparse
import time

import arviz as az
import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import diagnostics, models
from cameo_mcmc.diagnostics.report import behaviour_summary, chain_finals


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--priors", nargs="+", default=["flat", "normal:5", "normal:10"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[31, 32, 33, 34, 35, 36, 37, 38])
    ap.add_argument("--model", default="cliff")
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--steps", type=int, default=None, help="K a chain (default: the model's num_steps)")
    args = ap.parse_args(argv)
    print(f"{'prior':>10} {'seed':>4} {'norm at K/4, K/2, K':>22} {'R-hat':>6} {'solved':>6} {'goal':>5} {'wall s':>6}",
          f"{'late solved':>11} {'shortest':>8}", flush=True)
    grid = args.model == "gridworld"
    for prior in args.priors:
        model = models.get(args.model, prior=prior)
        K = args.steps or model.defaults["num_steps"]
        rows = []
        for seed in args.seeds:
            t0 = time.perf_counter()
            r = cm.sample(model.algorithm(), jax.random.key(seed), num_chains=args.chains, num_steps=K, progress=False)
            idata = diagnostics.to_inference_data(r, model, seed=seed)
            wall = time.perf_counter() - t0
            norm = np.linalg.norm(np.asarray(r.positions), axis=-1).mean(0)[[K // 4 - 1, K // 2 - 1, K - 1]]
            rhat = float(az.rhat(idata.posterior[["mean_return"]])["mean_return"])
            fin = chain_finals(idata, model, seed=seed)
            solved = int(fin["solved_in_mean"].sum())
            goal = bool((fin["goal_rate"] > 0.5).all()) if "goal_rate" in fin else False
            late, short = np.nan, 0
            if grid:
                b = behaviour_summary(idata, model, burn_in=0.5, seed=seed)
                late, short = b.get("solved_fraction", 0.0), b.get("distinct_shortest_paths", 0)
                total = b.get("shortest_paths", 0)
            rows.append((rhat, solved, goal, late, short))
            print(f"{prior:>10} {seed:4d} {', '.join(f'{x:.0f}' for x in norm):>22} {rhat:6.2f} {solved:4d}/{args.chains} "
                  f"{str(goal):>5} {wall:6.0f}" + (f" {late:11.2f} {short:4d}/{total}" if grid else ""), flush=True)
        rh, so, go, la, sh = (np.asarray(x) for x in zip(*rows))
        c = args.chains
        print(f"{prior:>10}: R-hat <= 1.1 in {int((rh <= 1.1).sum())} of {len(rh)} (median {np.median(rh):.2f}); "
              f">= {3 * c // 4} of {c} solved in {int((so >= 3 * c // 4).sum())}; all {c} in {int((so == c).sum())}; "
              f"every chain at the goal in {int(go.sum())}", flush=True)
        if grid:
            print(f"{prior:>10}: late draws solved >= 75 % in {int((la >= 0.75).sum())} of {len(la)} (mean {la.mean():.2f}); "
                  f">= 6 shortest paths in {int((sh >= 6).sum())} (paths per run: {sorted(sh.tolist())})", flush=True)


if __name__ == "__main__":
    main()
