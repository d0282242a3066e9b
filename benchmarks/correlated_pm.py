"""Correlated pseudo-marginal (Deligiannidis, Doucet & Pitt 2018) against the uncorrelated
exact kernel: ESS per env step on cartpole and the grids, whatever it shows.

For each model, the exact PM kernel (``cameo_mcmc.mcwm(model, refresh_current=False)``) with the
model's defaults, then the same with ``correlation=rho`` for each rho, C chains x K steps from
the same key (same initial thetas). Printed per run: acceptance, the sd of the log-estimate
ratio log U(theta') - log U(theta) over the steps (what the correlation is meant to shrink:
with common random numbers nearby thetas get nearby estimates), env steps, the bulk ESS of
the mean return and the median bulk ESS over theta's components (ArviZ), each per 1,000 env
steps, and the final policies' mean return on 50 fresh episodes (mixing is worth nothing if
the chains sit somewhere worse).

    python benchmarks/correlated_pm.py [--quick] [--models cartpole cliff gridworld] [--seed 0] [--sigma S]
"""

from __future__ import annotations

import argparse
import time

import arviz as az
import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models

SIZES = {"cartpole": (8, 200), "cliff": (8, 2000), "gridworld": (8, 1000), "acrobot": (4, 200)}
QUICK = {"cartpole": (4, 60), "cliff": (4, 400), "gridworld": (4, 300), "acrobot": (2, 40)}


def one(model, rho, chains, steps, seed, sigma=None):
    alg = cm.mcwm(model, refresh_current=False, correlation=rho, sigma=sigma)
    t0 = time.perf_counter()
    res = cm.sample(alg, jax.random.key(seed), num_chains=chains, num_steps=steps, progress=False)
    wall = time.perf_counter() - t0
    idata = cm.diagnostics.to_inference_data(res, model, seed=seed)
    steps_used = int(idata.sample_stats["env_steps"].values.sum())
    d = np.asarray(res.infos.proposal_log_estimate - res.infos.current_log_estimate, np.float64)
    d = d[np.isfinite(d)]
    half = idata.posterior.sizes["draw"] // 2
    post = idata.posterior.isel(draw=slice(half, None))
    ess_ret = float(az.ess(post[["mean_return"]], method="bulk")["mean_return"])
    ess_theta = float(np.nanmedian(az.ess(post[["theta"]], method="bulk")["theta"].values))
    final = np.asarray(res.positions[:, -1])
    keys = jax.random.split(jax.random.key(seed + 1), chains)
    ret = np.asarray(jax.vmap(lambda th, k: model.evaluate(th, k, 50))(final, keys))
    return {
        "rho": "none" if rho is None else f"{rho:g}", "acceptance": float(np.mean(res.infos.is_accepted)),
        "sd_log_ratio": float(np.std(d)) if len(d) else float("nan"), "env_steps": steps_used,
        "ess_return_per_1k": 1000 * ess_ret / steps_used, "ess_theta_per_1k": 1000 * ess_theta / steps_used,
        "final_return": float(ret.mean()), "solved": int(np.asarray(model.solved(ret)).sum()), "wall_s": wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--models", nargs="+", default=["cartpole", "cliff", "gridworld"])
    ap.add_argument("--rhos", nargs="+", type=float, default=[0.9, 0.99])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sigma", type=float, default=None, help="proposal scale (default: the model's)")
    args = ap.parse_args()
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}; ESS over the second half of the draws; "
          f"sigma {'the models' if args.sigma is None else args.sigma}")
    header = (f"{'model':10} {'rho':>5} {'accept':>7} {'sd logratio':>11} {'env steps':>11} "
              f"{'ESS(G)/1k':>10} {'ESS(th)/1k':>10} {'final G':>8} {'solved':>7} {'wall s':>7}")
    print(header + "\n" + "-" * len(header))
    for name in args.models:
        model = models.get(name)
        chains, steps = (QUICK if args.quick else SIZES)[name]
        for rho in [None, *args.rhos]:
            r = one(model, rho, chains, steps, args.seed, args.sigma)
            print(f"{name:10} {r['rho']:>5} {r['acceptance']:7.3f} {r['sd_log_ratio']:11.3g} "
                  f"{r['env_steps']:11,d} {r['ess_return_per_1k']:10.3g} {r['ess_theta_per_1k']:10.3g} "
                  f"{r['final_return']:8.1f} {r['solved']:>3d}/{chains:<3d} {r['wall_s']:7.1f}", flush=True)


if __name__ == "__main__":
    main()
