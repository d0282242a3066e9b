"""The README's main job (``cameo-mcmc run cliff``: the model's default kernel, 4 chains, its
default K) over seeds, with hyperparameters overridden: the probe behind its defaults.

    python benchmarks/main_job_probe.py --seeds 11 12 13 14 --settings default prior=normal:2

A setting is ``default`` or NAME=VALUE[,NAME=VALUE...] of the kernel's hyperparameters
(``prior`` goes to ``models.get``; ``warmup=STEPS`` first adapts each chain's random-walk scale for
STEPS of the run's steps, ``sampling.warmup.sample_adapted``, with ``target_acceptance=A``). Prints, per setting and seed: chains solved in mean (final
policy on 100 fresh episodes), R-hat of mean_return over the whole run (the main job's
report), env steps and wall time; then the runs with >= 3 of 4 solved, and with R-hat <= 1.1
(or undefined because every chain's draws are one constant), with 90 % Wilson intervals.
"""

from __future__ import annotations

import argparse
import time

import arviz as az
import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics import to_inference_data
from cameo_mcmc.diagnostics.behaviour import final_policies
from cameo_mcmc.diagnostics.summary import undefined_is_nan
from cameo_mcmc.sampling.warmup import sample_adapted
from cameo_mcmc.study.reproduce import wilson


def _value(text: str):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def parse(setting: str) -> dict:
    if setting == "default":
        return {}
    return {k: _value(v) for k, v in (kv.split("=") for kv in setting.split(","))}


def run(name: str, hyper: dict, seed: int, chains: int) -> dict:
    hyper = dict(hyper)
    model = models.get(name, prior=hyper.pop("prior", None))
    steps = int(hyper.pop("num_steps", model.defaults["num_steps"]))
    warmup = int(hyper.pop("warmup", 0))
    t0 = time.perf_counter()
    if warmup:
        res = sample_adapted(model, jax.random.key(seed), kernel=hyper.pop("kernel", "pm"), num_chains=chains,
                             num_steps=steps - warmup, warmup_steps=warmup, **hyper)
    else:
        algo = model.algorithm(hyper.pop("kernel", None), **hyper)
        res = cm.sample(algo, jax.random.key(seed), num_chains=chains, num_steps=steps, progress=False)
    wall = time.perf_counter() - t0
    final = final_policies(model, np.asarray(res.final_state.position), jax.random.fold_in(jax.random.key(seed), 99), 100)
    idata = to_inference_data(res, model, seed=seed)
    ret = idata.posterior["mean_return"]
    with undefined_is_nan():
        rhat = float(az.rhat(ret)["mean_return"])
    constant = bool(np.ptp(ret.values) == 0)
    env = int(np.asarray(res.infos.env_steps, np.int64).sum())
    return dict(solved=int(final["solved_in_mean"].sum()), rhat=rhat, constant=constant, env=env, wall=wall,
                ret=float(final["mean_return"].mean()))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="cliff", choices=models.NAMES)
    ap.add_argument("--seeds", type=int, nargs="+", default=[11, 12, 13, 14])
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--settings", nargs="+", default=["default"])
    args = ap.parse_args(argv)
    print(f"{args.model}: the main job, {args.chains} chains, seeds {args.seeds}")
    print(f"{'setting':>36} {'seed':>5} {'solved':>7} {'final return':>12} {'R-hat':>7} {'env steps':>11} {'s':>5}")
    for setting in args.settings:
        rows = []
        for seed in args.seeds:
            r = run(args.model, parse(setting), seed, args.chains)
            rows.append(r)
            print(f"{setting:>36} {seed:>5} {r['solved']:>4}/{args.chains} {r['ret']:>12.1f} {r['rhat']:>7.2f} "
                  f"{r['env']:>11,} {r['wall']:>5.0f}", flush=True)
        n = len(rows)
        ok = sum(r["solved"] >= int(np.ceil(0.75 * args.chains)) for r in rows)
        mixed = sum((r["rhat"] <= 1.1) or (r["constant"] and not np.isfinite(r["rhat"])) for r in rows)
        chains = sum(r["solved"] for r in rows)
        for what, k, m in (("runs with >= 75 % solved", ok, n), ("runs with R-hat <= 1.1", mixed, n),
                           ("chains solved", chains, n * args.chains)):
            _, lo, hi = wilson(k, m)
            print(f"  {setting}: {what}: {k}/{m} [{lo:.0%}, {hi:.0%}]")
        print(f"  {setting}: mean wall {np.mean([r['wall'] for r in rows]):.0f} s a run (sampling only)")


if __name__ == "__main__":
    main()
