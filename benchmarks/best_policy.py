"""The validated best policy of the default run, over seeds, beside the chains' final policies.

    python benchmarks/best_policy.py acrobot --seeds 31 32 33 34 35 36 37 38

For each seed: the model's default run (``model.algorithm()``, 4 chains, the model's
``num_steps``: what ``cameo-mcmc run MODEL`` samples), then on fresh episodes that no chain saw
(``diagnostics``' evaluation streams):

- the chains' final policies, 100 episodes each (``chain_finals``: the run's own figure);
- the validated best (``validated_best``): the best retained draw chosen on 100 episodes of
  each of up to 200 candidates, scored on 100 other episodes, with its 95 % interval;
- with ``--oracle E``: every candidate on E episodes of a fourth stream (E = 1000: standard
  errors under 1 on acrobot), the candidates' own quality: the median and the best of them
  bound what any rule that picks among them can validate.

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
from cameo_mcmc.diagnostics import behaviour as bh
from cameo_mcmc.diagnostics.report import chain_finals

ORACLE = 7004  # fold_in tag: a stream apart from validated_best's (7001-7003)
BURN_IN, MAX_CANDIDATES = 0.5, 200  # validated_best's candidates, which the oracle scores again


def interval(x) -> str:
    x = np.asarray(x, float)
    if len(x) < 2:
        return f"{x.mean():.1f}"
    h = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
    return f"{x.mean():.1f} [{x.mean() - h:.1f}, {x.mean() + h:.1f}]"


def oracle(idata, model, seed: int, num_episodes: int) -> np.ndarray:
    """Each candidate of ``validated_best`` (the same burn-in and thinning) on ``num_episodes``
    episodes of a stream of its own: their mean returns."""
    chain, draw = bh.retained_index(idata.sample_stats["is_accepted"].values, BURN_IN, MAX_CANDIDATES)
    thetas = np.asarray(idata.posterior["theta"].values, np.float32)[chain, draw]
    key = jax.random.fold_in(jax.random.key(seed), ORACLE)
    return bh.evaluate_policies(model, thetas, key, num_episodes).returns.mean(1)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("--seeds", nargs="+", type=int, default=[31, 32, 33, 34, 35, 36, 37, 38])
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--steps", type=int, default=None, help="default: the model's num_steps")
    ap.add_argument("--target", type=float, default=None, help="default: the model's solved_threshold")
    ap.add_argument("--save", default=None, help="a folder: each seed's run as SEED.nc (re-scored without sampling)")
    ap.add_argument("--sigma", type=float, default=None, help="the random walk's scale (default: the model's)")
    ap.add_argument("--temperature", type=float, default=None, help="T of the target (default: the model's)")
    ap.add_argument("--episodes", type=int, default=None, help="N, episodes an estimate (default: the model's)")
    ap.add_argument("--kernel", default=None, help="a registered kernel (default: the model's)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="another hyperparameter of the kernel (a number where it parses as one), repeatable")
    ap.add_argument("--oracle", type=int, default=0, metavar="E",
                    help="score every candidate on E more fresh episodes (0: off)")
    args = ap.parse_args(argv)
    hyper = {k: v for k, v in (("sigma", args.sigma), ("temperature", args.temperature),
                               ("num_episodes", args.episodes)) if v is not None}
    for item in args.set:
        name, _, value = item.partition("=")
        try:
            hyper[name] = int(value) if value.lstrip("-").isdigit() else float(value)
        except ValueError:
            hyper[name] = value
    if args.kernel:
        hyper = {"kernel": args.kernel, **hyper}
    model = models.get(args.model)
    steps = args.steps or model.defaults["num_steps"]
    target = model.solved_threshold if args.target is None else args.target
    print(f"{model.name}: {model.algorithm(**hyper).kernel_name} {hyper or ''}, {args.chains} chains x {steps} steps; "
          f"target {target:g}", flush=True)
    print(f"{'seed':>5} {'env steps':>11} {'wall s':>7} {'final (mean of chains)':>23} "
          f"{'best: selection':>16} {'validated [95 %]':>24}" + (" candidates: n, median, best" if args.oracle else ""),
          flush=True)
    finals, validated, best_candidates = [], [], []
    for seed in args.seeds:
        t0 = time.perf_counter()
        r = cm.sample(model.algorithm(**hyper), jax.random.key(seed), num_chains=args.chains, num_steps=steps,
                      progress=False)
        idata = diagnostics.to_inference_data(r, model, seed=seed)
        wall = time.perf_counter() - t0
        if args.save:
            diagnostics.save(idata, f"{args.save}/{seed}.nc")
        f = chain_finals(idata, model, seed=seed)["mean_return"].mean()
        best = diagnostics.validated_best(idata, model, seed=seed, burn_in=BURN_IN, max_candidates=MAX_CANDIDATES)
        finals.append(f)
        env_steps = int(idata.sample_stats["env_steps"].values.sum())
        if best.empty:  # no accepted draw after the burn-in: nothing to pick from
            print(f"{seed:5d} {env_steps:11,d} {wall:7.0f} {f:23.1f} {'no candidates':>16}", flush=True)
            continue
        row = best.iloc[0]
        validated.append(row.validated_mean)
        print(f"{seed:5d} {env_steps:11,d} {wall:7.0f} {f:23.1f} {row.selection_mean:16.1f} "
              f"{row.validated_mean:8.1f} [{row.validated_low:.1f}, {row.validated_high:.1f}]", end="", flush=True)
        if args.oracle:
            means = oracle(idata, model, seed, args.oracle)
            best_candidates.append(means.max())
            print(f" {len(means):4d} {np.median(means):7.1f} {means.max():7.1f}", end="")
        print(flush=True)
    hits = int(np.sum(np.asarray(validated) >= target))
    print(f"over {len(args.seeds)} seeds: final policies {interval(finals)}; validated best {interval(validated or [np.nan])}; "
          f"validated best >= {target:g} in {hits} of {len(args.seeds)}", flush=True)
    if best_candidates:
        print(f"the best candidate ({args.oracle} episodes each) {interval(best_candidates)}; >= {target:g} in "
              f"{int(np.sum(np.asarray(best_candidates) >= target))} of {len(args.seeds)}", flush=True)


if __name__ == "__main__":
    main()
