"""``cameo-mcmc run``: sample a model, print the summary, write samples.nc and report.html."""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any, Callable

import jax
import numpy as np
import pandas as pd

from cameo_mcmc.diagnostics import report, save
from cameo_mcmc.diagnostics.comparison import comparison_row, comparison_table
from cameo_mcmc.diagnostics.retained import behaviour_summary
from cameo_mcmc.episodes.tuning import EFFICIENT_SD, log_estimate_sd_model
from cameo_mcmc.kernels.hyperparameters import PROPOSAL, TARGET
from cameo_mcmc.files import atomic_write
from cameo_mcmc.kernels import specs

from .common import (
    FLAG_HYPER,
    HYPER_FLAGS,
    TEMPERING_FLAGS,
    CLIError,
    check_output_folder,
    get_model,
    print_summary,
    sample_model,
    total_env_steps,
    validate,
)

RUN_FILE = "run.json"  # the run's arguments, for --resume


RUN_ARGS = ("model", "kernel", "preset", "prior", "pit", "solved_threshold", "env_params",
            "chains", "steps", "seed", "no_compare",
            "checkpoint_every") + HYPER_FLAGS + ("aggregation",) + TEMPERING_FLAGS


def resume_args(args: argparse.Namespace) -> argparse.Namespace:
    """``run --resume DIR``: the arguments the run was started with (DIR/run.json)."""
    path = os.path.join(args.resume, RUN_FILE)
    try:
        with open(path) as f:
            saved = json.load(f)
    except (OSError, ValueError) as e:
        raise CLIError(f"--resume {args.resume}: no readable {RUN_FILE} ({type(e).__name__}); "
                       f"was the run started with --checkpoint-every?") from None
    for k in RUN_ARGS:
        setattr(args, k, saved.get(k))
    args.out, args.force = args.resume, True
    return args


# The exit status of a run whose samples were written but whose summary, comparison or report
# failed afterwards (one warning line each; `cameo-mcmc report OUT` rebuilds the report).
EXIT_AFTER_SAMPLES = 3


def run_setup(args: argparse.Namespace):
    """(model, kernel name, the kernel's flags) of a ``run``'s arguments, checked: what
    ``sample_model`` samples."""
    model = get_model(args.model, args.preset, args.prior, args.pit, args.solved_threshold, args.env_params)
    hyper = {k: getattr(args, k) for k in HYPER_FLAGS + ("aggregation",) + TEMPERING_FLAGS}
    kernel = args.kernel or model.defaults.get("kernel", "cameo")
    validate(model, kernel, hyper)
    return model, kernel, hyper


def run_command(args: argparse.Namespace) -> int:
    """Sample, write samples.nc and run.json at once, then the summary, the comparison and the
    report; what fails after the samples are on disk is a warning line and exit status 3."""
    if args.resume:
        if args.model is not None:
            raise CLIError("--resume DIR takes the run's own arguments: give no MODEL")
        args = resume_args(args)
    elif args.model is None:
        raise CLIError("give a MODEL (cartpole, acrobot, cliff, gridworld, gymnax:NAME) or --resume DIR")
    model, kernel, hyper = run_setup(args)
    out = args.out or os.path.join("runs", f"{model.name}-{kernel}")
    check_output_folder(out, args.force)
    run_file = os.path.join(out, RUN_FILE)
    if not args.resume:  # the run's arguments, before any work: --resume reads them
        atomic_write(run_file, lambda tmp: _dump({k: getattr(args, k) for k in RUN_ARGS}, tmp), ".json")
    checkpoint = out if args.checkpoint_every is not None else None
    idata = sample_model(model, kernel, hyper, args.chains, args.steps, args.seed, not args.no_progress,
                         checkpoint=checkpoint, checkpoint_every=args.checkpoint_every)
    samples = save(idata, os.path.join(out, "samples.nc"))
    print(f"wrote {samples} and {run_file}")
    failed = []

    def after(what: str, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except Exception as e:  # noqa: BLE001 - the samples are safe: say what failed, go on
            failed.append(what)
            detail = str(e).strip().splitlines()[0][:200] if str(e).strip() else ""
            print(f"warning: {what} failed ({type(e).__name__}{': ' + detail if detail else ''}); the samples "
                  f"are in {samples}: `cameo-mcmc report {out}` rebuilds the report", file=sys.stderr)
            return None

    after("the summary", lambda: print_summary(idata, model))
    if "smc_levels" not in idata.groups():  # SMC's stratified estimates: its levels' acceptance says it
        after("the estimator-noise check", lambda: print_noise(idata, model, args.seed))
    comparison, summary = None, None
    if kernel != "mcwm" and not args.no_compare:
        summary = after("the behaviour summary", lambda: behaviour_summary(idata, model, seed=args.seed))
        if summary is not None:
            comparison = after("the comparison", lambda: compare(idata, model, kernel, hyper, args, summary))
    html = after("the report", lambda: report(idata, os.path.join(out, "report.html"), seed=args.seed,
                                               comparison=comparison, summary=summary))
    if html is not None:
        print(f"wrote {html}")
    return EXIT_AFTER_SAMPLES if failed else 0


def _dump(obj: dict, path: str) -> None:
    with open(path, "w") as f:
        json.dump(obj, f, indent=1)


def compare(idata, model, kernel: str, hyper: dict, args: argparse.Namespace, summary: dict) -> list:
    """The run against MCwM (and, for pt-*, its kernel at one temperature) at the same env-step
    budget: the rows of the report's comparison table, printed."""
    budget = total_env_steps(idata) + int(idata.posterior.attrs.get("adaptation_env_steps", 0))
    used = json.loads(idata.posterior.attrs.get("hyperparameters", "{}"))  # the run's, defaults included
    shared = {k: used.get(k, hyper[k]) for k in PROPOSAL + TARGET}
    comparison = [comparison_row(idata, model, seed=args.seed, summary=summary)]
    baselines = ["mcwm"]
    if kernel.startswith("pt-") and kernel != "pt-mcwm":  # the same kernel at one temperature
        baselines.insert(0, kernel[3:])
    if "exploration" in specs.get(kernel).phases and int(idata.posterior.attrs.get("exploration_steps", 0)):
        baselines.insert(0, "pm")  # the same exact chain without the exploration phase
    own = specs.get(kernel).driver == "sample_smc"  # against the model's default kernel (and MCwM), own defaults
    if own:  # the model's chains' kernel: its default, or exact PM where the default is this one
        default = model.defaults.get("kernel", "pm")
        baselines.insert(0, "pm" if default in (kernel, "mcwm") else default)
    for base in baselines:
        label = {"mcwm": "MCwM", "pm": "exact PM", "cameo": "CAMEO"}.get(base, base)
        print(f"{label} with the same budget ({budget:,} env steps, adaptation and exploration included) "
              f"for the report's comparison table")
        takes = specs.get(base).hyperparameters  # the baseline's options of the run's
        given = {} if own else shared if base == "mcwm" else {
            **{k: v for k, v in hyper.items() if FLAG_HYPER.get(k, k) in takes and k not in TEMPERING_FLAGS}, **shared}
        baseline = sample_model(model, base, given, args.chains, None, args.seed, False, budget=budget)
        comparison.append(comparison_row(baseline, model, seed=args.seed))
    with pd.option_context("display.width", 160, "display.precision", 3):
        print(comparison_table(comparison).to_string(index=False))
    return comparison


def print_noise(idata, model, seed: int) -> None:
    """The sd of log U_N at the chains' final theta against the efficient range."""
    used = json.loads(idata.posterior.attrs.get("hyperparameters", "{}"))
    n, t = int(used.get("num_episodes", model.defaults["num_episodes"])), float(used.get("temperature", 1.0))
    final = idata.posterior["theta"].values[:, -1]
    repeats = max(16, 100 // n)  # a pool of 100 episodes (the final policies' size) when N <= 6
    sd = log_estimate_sd_model(model, final, jax.random.fold_in(jax.random.key(seed), 7), (n,), repeats,
                               temperature=t, gamma=float(used.get("gamma", 1.0)), pool_episodes=100,
                               utility=used.get("utility", "mean-exp"))[0]
    lo, hi = EFFICIENT_SD
    print(f"estimator noise: sd of log U_N (N = {n}, T = {t:g}) at the chains' final theta over {repeats} "
          f"fresh estimates: median {np.median(sd):.3g} (min {sd.min():.3g}, max {sd.max():.3g}); "
          f"the efficient range (Doucet et al. 2015) is {lo:g}-{hi:g}")
    if np.median(sd) > 2 * hi:
        print(f"warning: far above the efficient range: an exact pseudo-marginal chain sticks after a "
              f"lucky over-estimate. `cameo-mcmc tune {model.name}` measures the sd against N; when it "
              f"does not fall with N (returns spread over many units of T) raise T or use --correlation")
    elif np.all(sd == 0):
        print("note: every episode of the final policies returned the same (deterministic policies, or a "
              "sparse reward's plateau): the sd at them says nothing about the points the chains passed "
              "through; `cameo-mcmc tune "
              f"{model.name} --run OUT` measures it along the run")
