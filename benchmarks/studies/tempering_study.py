"""pt-pm on the cliff over independent seeds, beside the single-temperature exact PM chain and
MCwM with the same env-step budget (ladder adaptation included) and the same target (T, N,
sigma, prior): what `cameo-mcmc run cliff --kernel pt-pm --chains 8` does, repeated.

    python benchmarks/tempering_study.py [--seeds 3026 ... ] [--model cliff]

Seeds 3026-3033 by default (the study's main-job seeds; the tempering defaults were chosen
on seeds 1 and 2, ``benchmarks/tempering_probe.py@2a7350c``). Solved: the final policy's mean return
over 100 fresh episodes reaches the model's threshold. Prints one row per seed and kernel,
then the pooled fraction of chains solved with a 90 % Wilson interval.
"""

import argparse
import time

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics.inference_data import env_steps
from cameo_mcmc.sampling.ladder_adaptation import sample_tempered
from cameo_mcmc.study.statistics import wilson


def solved(model, positions, seed):
    th = positions[:, -1]
    ret = np.array([np.mean(np.asarray(model.evaluate(th[c], jax.random.fold_in(jax.random.key(seed), 10_000 + c))))
                    for c in range(th.shape[0])])
    return ret >= model.solved_threshold, ret


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(3026, 3034)))
    ap.add_argument("--model", default="cliff")
    ap.add_argument("--chains", type=int, default=8)
    ap.add_argument("--level-acceptance", type=float, default=None,
                    help="also adapt each level's proposal scale in the ladder's rounds (pt-pm only)")
    ap.add_argument("--no-baselines", action="store_true", help="pt-pm alone")
    args = ap.parse_args()
    model = models.get(args.model)
    opts = dict(model.defaults.get("tempering", {}))
    steps = opts.pop("num_steps")
    T = opts.get("temperature", model.defaults["temperature"])
    if args.level_acceptance is not None:
        opts["level_acceptance"] = args.level_acceptance
    baselines = () if args.no_baselines else ("pm", "mcwm")
    totals = {k: [0, 0] for k in ("pt-pm",) + baselines}
    print(f"{args.model}: pt-pm {opts}, {steps} steps; baselines at T = {T}, same env steps per chain")
    for seed in args.seeds:
        t = time.time()
        r = sample_tempered(model, jax.random.key(seed), kernel="pm", num_chains=args.chains,
                            num_steps=steps, **opts)
        budget = int(env_steps(r.infos).sum()) + r.metadata["adaptation_env_steps"]
        runs = {"pt-pm": (r, time.time() - t)}
        if args.level_acceptance is not None:
            scales = r.metadata["tempering_adaptation"]["scales"]
            print(f"seed {seed} adapted level scales {np.round(scales, 2).tolist()}", flush=True)
        for kernel in baselines:
            t = time.time()
            b = cm.sample_budget(model.algorithm(kernel, temperature=T), jax.random.key(seed),
                                 num_chains=args.chains, budget=budget, segment=500)
            runs[kernel] = (b, time.time() - t)
        for kernel, (res, wall) in runs.items():
            ok, ret = solved(model, res.positions, seed)
            totals[kernel][0] += int(ok.sum())
            totals[kernel][1] += len(ok)
            spent = int(env_steps(res.infos).sum()) + (res.metadata or {}).get("adaptation_env_steps", 0)
            print(f"seed {seed} {kernel:6s} solved {int(ok.sum())}/{len(ok)}  env steps/chain "
                  f"{spent / args.chains / 1e6:5.1f}M  MH steps {res.positions.shape[1]:6d}  {wall:5.0f} s  "
                  f"final returns {np.round(ret, 1).tolist()}", flush=True)
    for kernel, (k, n) in totals.items():
        p, lo, hi = wilson(k, n)
        print(f"{kernel:6s} {k}/{n} chains solved: {p:.0%} [{lo:.0%}, {hi:.0%}] (90 % Wilson)")


if __name__ == "__main__":
    main()
