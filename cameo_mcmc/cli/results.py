"""``cameo-mcmc report``, ``export`` (a portfolio) and ``compare`` (kernels at one env-step budget)."""

from __future__ import annotations

import argparse
import os
import tempfile

import cameo_mcmc as cm
from cameo_mcmc.files import atomic_write
from cameo_mcmc.diagnostics import model_from_idata, report, save
from cameo_mcmc.diagnostics.comparison import comparison_row, comparison_table

from .common import CLIError, get_model, load_run, print_summary, sample_model


def report_command(args: argparse.Namespace) -> int:
    nc, idata = load_run(args.run)
    out = args.out or os.path.join(os.path.dirname(os.path.abspath(nc)), "report.html")
    model = model_from_idata(idata)
    if model is not None:
        print_summary(idata, model)
    print(f"wrote {report(idata, out)}")
    return 0


RUN_FILES = ("samples.nc", "report.html", "run.json", "checkpoint.npz")  # what a run folder keeps


def check_export_target(out: str, samples: str, force: bool) -> None:
    """Before any work: ``--out`` is a new file (or ``--force``), never the run's own files, and
    writable (checked by writing a probe there, as ``run`` checks its folder)."""
    if os.path.isdir(out):
        raise CLIError(f"--out {out} is a folder; give the portfolio's file name (e.g. portfolio.nc)")
    target = os.path.realpath(out)
    run_folder = os.path.dirname(os.path.realpath(samples))
    if target == os.path.realpath(samples) or (
            os.path.dirname(target) == run_folder and os.path.basename(target) in RUN_FILES):
        raise CLIError(f"--out {out} is one of the run's own files ({', '.join(RUN_FILES)}): the portfolio "
                       f"would replace it; choose another name")
    if os.path.exists(out) and not force:
        raise CLIError(f"--out {out} exists; pass --force to overwrite it or choose another name")
    folder = os.path.dirname(os.path.abspath(out))
    try:
        os.makedirs(folder, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=folder)
        os.close(fd)
        os.remove(probe)
    except OSError as e:
        raise CLIError(f"--out {out}: cannot create or write there ({e.strerror or type(e).__name__})") from None


def export_command(args: argparse.Namespace) -> int:
    samples, idata = load_run(args.run)
    model = model_from_idata(idata)
    if model is None:
        raise CLIError(f"{args.run}: the run's model is not one of cameo_mcmc.models")
    check_export_target(args.out, samples, args.force)
    try:
        ds = cm.portfolio(idata, model, solved=args.solved, distinct=args.distinct,
                          min_distance=args.min_distance, num_episodes=args.episodes,
                          burn_in=args.burn_in, max_policies=args.max_policies, seed=args.seed)
    except ValueError as e:
        raise CLIError(str(e)) from None
    a = ds.attrs
    print(f"{a['candidates']} retained policies scored on {a['num_episodes']} fresh episodes each "
          f"({a['candidates_solved']} solve in mean); {ds.sizes['policy']} distinct by "
          f"{a['distinct']}{' among the solved' if args.solved else ''} (validated_mean_return: on "
          f"{a['num_episodes']} other fresh episodes, without the selection's upward bias):")
    cols = [c for c in ("chain", "draw", "mean_return", "validated_mean_return", "q05", "cvar10", "failure_prob", "path_length",
                        "solved", "path") if c in ds]
    if ds.sizes["policy"]:
        print(ds[cols].to_dataframe().drop(columns=["param"], errors="ignore").to_string(
            float_format=lambda v: f"{v:.3g}"))
    print(f"wrote {cm.save_portfolio(ds, args.out)} (cameo_mcmc.load_policy(FILE, i) -> policy(obs) -> action)")
    return 0


def compare_command(args: argparse.Namespace) -> int:
    import json

    models_ = [get_model(name) for name in args.models]
    if args.budget is not None and args.budget < 1:
        raise CLIError("--budget must be >= 1 env step")
    rows = []
    for model in models_:
        budget = args.budget or default_budget(model, args.chains)
        one_step = one_step_cost(model, args.chains)
        if budget < one_step:
            raise CLIError(f"--budget {budget} is smaller than one step on {model.name} "
                           f"(~{one_step} env steps for {args.chains} chains)")
        runs = {}
        for kernel in ("cameo", "mcwm"):
            idata = sample_model(model, kernel, {}, args.chains, None, args.seed, not args.no_progress,
                            budget=budget)
            runs[kernel] = idata
            rows.append(comparison_row(idata, model, seed=args.seed))
        if args.out:
            for kernel, idata in runs.items():
                folder = os.path.join(args.out, f"{model.name}-{kernel}")
                save(idata, os.path.join(folder, "samples.nc"))
                report(idata, os.path.join(folder, "report.html"), seed=args.seed,
                       comparison=rows[-2:])
    import pandas as pd

    table = comparison_table(rows)
    with pd.option_context("display.width", 160, "display.precision", 3):
        print(table.to_string(index=False))
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        atomic_write(os.path.join(args.out, "compare.csv"), lambda tmp: table.to_csv(tmp, index=False), ".csv")

        def dump(tmp: str) -> None:
            with open(tmp, "w") as f:
                json.dump(rows, f, indent=1, default=float)

        atomic_write(os.path.join(args.out, "compare.json"), dump, ".json")
        print(f"wrote {os.path.join(args.out, 'compare.csv')}")
    return 0


def default_budget(model, chains: int) -> int:
    """About the default number of MCwM steps' worth of env steps."""
    return int(one_step_cost(model, chains) * model.defaults["num_steps"] / 4)


def one_step_cost(model, chains: int) -> int:
    """A rough env-step cost of one MCwM step (2N episodes of prior-draw length)."""
    import jax

    theta = model.policy.init(jax.random.key(0))
    traj = cm.rollout(model.env, model.policy, theta, jax.random.key(1), model.defaults["num_episodes"])
    return int(2 * chains * int(traj.lengths.sum()))
