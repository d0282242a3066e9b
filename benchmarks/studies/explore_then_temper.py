"""After the shared novelty's exploration, the exact phase as one chain or as a short ladder.

    python benchmarks/explore_then_temper.py --seeds 1 2 3 4 --levels 4 --min-beta 0.1

The cliff's default (``cameo-novelty``): 2000 steps of exploration, then the exact phase. Per
seed, from the same exploration (4 chains):

- ``exact``: the default's exact phase, 6000 steps of the cold chain (``end_exploration``);
- ``ladder``: non-reversible parallel tempering over exact pseudo-marginal levels
  (``tempered(model, "pm", betas=...)``, the prior untempered, so level k targets
  p(theta) E[exp(beta_k G / T)]: a ladder in temperature up to T / min_beta), its cold level
  started at the exploration's final points, the hotter ones from the policy's prior draws;
  as many steps as keep its env steps near the exact phase's (6000 / levels to start with,
  ``--ladder-steps``).

Printed per seed and arm: the exact phase's env steps, R-hat of the cold chains' mean return
over the phase (ArviZ), chains whose final policy solves the task on 100 fresh episodes, and
the ladder's round trips. A pilot for the mixing work: seeds 1-4 are tuning seeds.
"""

from __future__ import annotations

import argparse
import time

import arviz as az
import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import diagnostics, models
from cameo_mcmc.diagnostics.report import chain_finals
from cameo_mcmc.kernels.ladder import ladder
from cameo_mcmc.kernels.novelty_cameo import end_exploration
from cameo_mcmc.kernels.tempered_model import tempered
from cameo_mcmc.sampling.driver import initial_states


def rhat(mean_return: np.ndarray) -> float:
    """R-hat of ``[chain, draw]`` draws (ArviZ's rank-normalised split R-hat)."""
    return float(az.rhat(az.convert_to_dataset(mean_return))["x"])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3, 4])
    ap.add_argument("--levels", type=int, default=4)
    ap.add_argument("--min-beta", type=float, default=0.1)
    ap.add_argument("--explore", type=int, default=2000)
    ap.add_argument("--exact", type=int, default=6000)
    ap.add_argument("--ladder-steps", type=int, default=None)
    args = ap.parse_args(argv)
    model = models.get("cliff")
    chains = 4
    ladder_steps = args.ladder_steps or args.exact // args.levels
    betas = ladder(args.levels, args.min_beta)
    print(f"cliff: {args.explore} exploration steps, then exact {args.exact} steps or a ladder of {args.levels} "
          f"levels (betas {np.round(betas, 3).tolist()}) for {ladder_steps} steps", flush=True)
    print(f"{'seed':>4} {'arm':>7} {'env steps':>11} {'wall s':>7} {'R-hat':>6} {'solved':>6} {'round trips':>11}",
          flush=True)
    for seed in args.seeds:
        key = jax.random.key(seed)
        algo = cm.cameo(model, explore_steps=args.explore)
        start = initial_states(algo, jax.random.fold_in(key, 0), num_chains=chains)
        explored = cm.sample(algo, jax.random.fold_in(key, 0), num_chains=chains, num_steps=args.explore,
                             progress=False, initial_state=start)
        t0 = time.perf_counter()
        exact = cm.sample(algo, jax.random.fold_in(key, 1), num_chains=chains, num_steps=args.exact, progress=False,
                          initial_state=end_exploration(explored.final_state, args.explore))
        wall = time.perf_counter() - t0
        idata = diagnostics.to_inference_data(exact, model, seed=seed)
        fin = chain_finals(idata, model, seed=seed)
        steps = int(idata.sample_stats["env_steps"].values.sum())
        print(f"{seed:4d} {'exact':>7} {steps:11,d} {wall:7.0f} {rhat(idata.posterior['mean_return'].values):6.2f} "
              f"{int(fin['solved_in_mean'].sum()):4d}/4 {'':>11}", flush=True)
        pt = tempered(model, "pm", betas=betas)
        t0 = time.perf_counter()
        run = cm.sample(pt, jax.random.fold_in(key, 2), num_chains=chains, num_steps=ladder_steps, progress=False,
                        initial_positions=explored.final_state.position)
        wall = time.perf_counter() - t0
        idata = diagnostics.to_inference_data(run, model, seed=seed)
        fin = chain_finals(idata, model, seed=seed)
        steps = int(idata.sample_stats["env_steps"].values.sum())
        trips = np.asarray(run.infos.round_trips)[:, -1].tolist()
        print(f"{seed:4d} {'ladder':>7} {steps:11,d} {wall:7.0f} {rhat(idata.posterior['mean_return'].values):6.2f} "
              f"{int(fin['solved_in_mean'].sum()):4d}/4 {str(trips):>11}", flush=True)


if __name__ == "__main__":
    main()
