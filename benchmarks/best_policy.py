"""The validated best policy of the default run, over seeds, beside the chains' final policies.

    python benchmarks/best_policy.py acrobot --seeds 31 32 33 34 35 36 37 38

For each seed: the model's default run (``model.algorithm()``, 4 chains, the model's
``num_steps``: what ``cameo-mcmc run MODEL`` samples), then on fresh episodes that no chain saw
(``diagnostics``' evaluation streams):

- the chains' final policies, 100 episodes each (``chain_finals``: the run's own figure);
- the validated best (``validated_best``): the best retained draw chosen on 100 episodes of
  each of up to 200 candidates, scored on 100 other episodes, with its 95 % interval.

Prints a row per seed, then over seeds: the mean of each figure with a t interval and the
seeds whose validated best reaches the paper's figure (``--target``, default the model's
``solved_threshold`` unless given).
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np
from scipy import stats

import cameo_mcmc as cm
from cameo_mcmc import diagnostics, models
from cameo_mcmc.diagnostics.report import chain_finals


def interval(x) -> str:
    x = np.asarray(x, float)
    if len(x) < 2:
        return f"{x.mean():.1f}"
    h = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
    return f"{x.mean():.1f} [{x.mean() - h:.1f}, {x.mean() + h:.1f}]"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("--seeds", nargs="+", type=int, default=[31, 32, 33, 34, 35, 36, 37, 38])
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--steps", type=int, default=None, help="default: the model's num_steps")
    ap.add_argument("--target", type=float, default=None, help="default: the model's solved_threshold")
    ap.add_argument("--save", default=None, help="a folder: each seed's run as SEED.nc (re-scored without sampling)")
    ap.add_argument("--sigma", type=float, default=None, help="the random walk's scale (default: the model's)")
    args = ap.parse_args(argv)
    hyper = {} if args.sigma is None else {"sigma": args.sigma}
    model = models.get(args.model)
    steps = args.steps or model.defaults["num_steps"]
    target = model.solved_threshold if args.target is None else args.target
    print(f"{model.name}: {model.algorithm(**hyper).kernel_name} {hyper or ''}, {args.chains} chains x {steps} steps; "
          f"target {target:g}", flush=True)
    print(f"{'seed':>5} {'env steps':>11} {'wall s':>7} {'final (mean of chains)':>23} "
          f"{'best: selection':>16} {'validated [95 %]':>24}", flush=True)
    finals, validated = [], []
    for seed in args.seeds:
        t0 = time.perf_counter()
        r = cm.sample(model.algorithm(**hyper), jax.random.key(seed), num_chains=args.chains, num_steps=steps,
                      progress=False)
        idata = diagnostics.to_inference_data(r, model, seed=seed)
        wall = time.perf_counter() - t0
        if args.save:
            diagnostics.save(idata, f"{args.save}/{seed}.nc")
        f = chain_finals(idata, model, seed=seed)["mean_return"].mean()
        best = diagnostics.validated_best(idata, model, seed=seed)
        row = best.iloc[0]
        finals.append(f)
        validated.append(row.validated_mean)
        env_steps = int(idata.sample_stats["env_steps"].values.sum())
        print(f"{seed:5d} {env_steps:11,d} {wall:7.0f} {f:23.1f} {row.selection_mean:16.1f} "
              f"{row.validated_mean:8.1f} [{row.validated_low:.1f}, {row.validated_high:.1f}]", flush=True)
    hits = int(np.sum(np.asarray(validated) >= target))
    print(f"over {len(args.seeds)} seeds: final policies {interval(finals)}; validated best {interval(validated)}; "
          f"validated best >= {target:g} in {hits} of {len(args.seeds)}", flush=True)


if __name__ == "__main__":
    main()
