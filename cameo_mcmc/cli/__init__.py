"""The ``cameo-mcmc`` command line: the parser and ``main``; one module per group of commands."""

from __future__ import annotations

import argparse
import os
import sys
import warnings

# ArviZ prints a banner about its coming refactor on import (once a day: a stamp in the user's
# cache): not the user's to act on, and the command's output is its own lines only (set before
# the imports below load ArviZ). The message starts with a newline: the pattern allows any
# leading whitespace, since a filter's message matches from the start.
warnings.filterwarnings("ignore", message=r"\s*ArviZ is undergoing a major refactor", category=FutureWarning)

from cameo_mcmc.envs.grids import PIT_MODES
from cameo_mcmc.episodes.estimators import UTILITIES
from cameo_mcmc.kernels import options
from cameo_mcmc.kernels.options import OPTIONS
from cameo_mcmc.kernels.registry import KERNELS, SPECS
from cameo_mcmc.models import ALL_NAMES, PRESETS
from cameo_mcmc.portfolios import DISTINCT
from cameo_mcmc.study.reproduce import GROUPS

from .common import CLIError, fail, flag_of
from .results import compare_command, export_command, report_command
from .run import run_command
from .tools import bench_command, demo_command, reproduce_command
from .tune import tune_command


def hyper_flags(p: argparse.ArgumentParser, ladder: bool = False) -> None:
    """The kernels' flags (``kernels.options``; with ``ladder`` the ladder's too), then the model's."""
    for option in OPTIONS:
        if ladder or option.name not in options.names(ladder=True):
            p.add_argument(options.flag_of(option.name), **options.argparse_kwargs(option))
    p.add_argument("--preset", choices=PRESETS, default="default",
                   help="the model's preset: default (the study's best) or paper (the paper as we read it)")
    p.add_argument("--prior", default=None, help="box, box:WIDTH, normal:SCALE or flat (default: the preset's)")
    p.add_argument("--pit", choices=PIT_MODES, default=None,
                   help="grids: a hazard ends the episode, or sends back to the start (default: the preset's)")


def _demo_parser(sub) -> None:
    demo = sub.add_parser("demo", help="roll out random policies on the four environments")
    demo.add_argument("--chains", type=int, default=8, help="policies per env (default 8)")
    demo.add_argument("--episodes", type=int, default=20, help="episodes per policy (default 20)")
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(func=demo_command)


def _run_parser(sub) -> None:
    run = sub.add_parser("run", help="sample a model, print a summary, write samples.nc and report.html",
                         epilog="Exit status: 0 done; 2 bad input (nothing sampled); 3 the samples were "
                                "written (samples.nc, run.json) but the summary, comparison or report failed "
                                "(one warning line each; `cameo-mcmc report OUT` rebuilds the report).")
    run.add_argument("model", nargs="?", default=None,
                     help=", ".join(ALL_NAMES) + ", gymnax:NAME (a gymnax environment: the [gymnax] extra) "
                          "or brax:NAME (the [brax] extra)")
    run.add_argument("--solved-threshold", dest="solved_threshold", type=float, default=None,
                     help="gymnax:NAME: the mean return that solves it (default: gymnasium's, where it has one)")
    run.add_argument("--env-param", dest="env_params", action="append", default=None, metavar="KEY=VALUE",
                     help="gymnax:NAME: a field of its parameters (max_steps_in_episode=200) or a keyword of its "
                          "constructor (DeepSea-bsuite's size=10); repeat for more")
    run.add_argument("--kernel", choices=KERNELS, default=None,
                     help="; ".join(f"{n}: {SPECS[n].summary}" for n in KERNELS)
                     + ". Default: the model's (models.get(MODEL).defaults['kernel'], chosen by the reproduction study)")
    run.add_argument("--chains", type=int, default=4, help="number of chains (default 4)")
    run.add_argument("--steps", type=int, default=None,
                     help="MH steps per chain (default: the model's, e.g. 200 for cartpole)")
    run.add_argument("--seed", type=int, default=0, help="integer >= 0 (default 0)")
    run.add_argument("--out", default=None,
                     help="folder for samples.nc and report.html (default runs/MODEL-KERNEL)")
    run.add_argument("--force", action="store_true", help="overwrite a run already in --out")
    run.add_argument("--checkpoint-every", dest="checkpoint_every", type=int, default=None,
                     help="write the chains' full state and draws to OUT/checkpoint.npz every K steps "
                          "(atomic); resume an interrupted run with --resume OUT")
    run.add_argument("--resume", default=None, metavar="DIR",
                     help="continue the checkpointed run in DIR with its own arguments")
    hyper_flags(run, ladder=True)
    run.add_argument("--no-compare", action="store_true",
                     help="skip the MCwM run with the same env-step budget for the report's table")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.set_defaults(func=run_command)


def _results_parsers(sub) -> None:
    rep = sub.add_parser("report", help="rebuild report.html from a saved run")
    rep.add_argument("run", help="a run folder (with samples.nc) or a samples NetCDF file")
    rep.add_argument("--out", default=None, help="where to write the report (default: next to the samples)")
    rep.set_defaults(func=report_command)

    ex = sub.add_parser("export", help="the distinct retained policies of a run, with their risk "
                        "profiles, as a NetCDF portfolio (cameo_mcmc.load_policy replays them)")
    ex.add_argument("run", help="a run folder (with samples.nc) or a samples NetCDF file")
    ex.add_argument("--out", required=True, help="the portfolio file to write (NetCDF; a new file, never the "
                    "run's own samples.nc or report)")
    ex.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    ex.add_argument("--solved", action="store_true", help="only policies that solve the task in mean")
    ex.add_argument("--distinct", choices=DISTINCT, default=None,
                    help="one policy per greedy path (grids' default), per visitation law at "
                         "Jensen-Shannon distance >= --min-distance (control tasks' default), per theta, or all")
    ex.add_argument("--min-distance", dest="min_distance", type=float, default=0.2,
                    help="--distinct visits: the smallest JS distance between kept policies (default 0.2)")
    ex.add_argument("--episodes", type=int, default=100, help="fresh episodes per policy (default 100)")
    ex.add_argument("--burn-in", dest="burn_in", type=float, default=0.5,
                    help="fraction of the draws discarded (default 0.5)")
    ex.add_argument("--max-policies", dest="max_policies", type=int, default=None)
    ex.add_argument("--seed", type=int, default=0, help="seed of the evaluation episodes")
    ex.set_defaults(func=export_command)


def _tune_parser(sub) -> None:
    tn = sub.add_parser("tune", help="choose N (episodes per estimate) from the sd of log U_N at "
                        "representative theta (Doucet et al. 2015's efficient range)")
    tn.add_argument("model", help="cartpole, acrobot, cliff or gridworld")
    tn.add_argument("--run", default=None, help="take theta from this run's second half (default: a "
                    "short MCwM run)")
    tn.add_argument("--chains", type=int, default=4, help="chains of the short run (default 4)")
    tn.add_argument("--steps", type=int, default=50, help="steps of the short run (default 50)")
    tn.add_argument("--thetas", type=int, default=8, help="representative theta (default 8)")
    tn.add_argument("--repeats", type=int, default=32, help="estimates per theta and N (default 32)")
    tn.add_argument("--candidates", type=int, nargs="+", default=[1, 2, 5, 10, 20, 50, 100, 200])
    tn.add_argument("--temperature", type=float, default=None, help="T (default: the model's)")
    tn.add_argument("--utility", choices=UTILITIES, default=None, help="log U_N's form (default: the model's)")
    tn.add_argument("--preset", choices=PRESETS, default="default")
    tn.add_argument("--prior", default=None)
    tn.add_argument("--pit", choices=PIT_MODES, default=None)
    tn.add_argument("--seed", type=int, default=0)
    tn.set_defaults(func=tune_command)


def _tools_parsers(sub) -> None:
    cmp_ = sub.add_parser("compare", help="CAMEO against MCwM with the same env-step budget")
    cmp_.add_argument("models", nargs="+", help="one or more models")
    cmp_.add_argument("--budget", type=int, default=None,
                      help="env steps per kernel and model (default: about a quarter of the model's "
                           "default MCwM run)")
    cmp_.add_argument("--chains", type=int, default=4)
    cmp_.add_argument("--seed", type=int, default=0)
    cmp_.add_argument("--out", default=None, help="folder for compare.csv/json and per-run reports")
    cmp_.add_argument("--no-progress", action="store_true")
    cmp_.set_defaults(func=compare_command)

    bench = sub.add_parser("bench", help="run the benchmarks (rollouts, MH steps, the moves' costs, CAMEO's "
                           "novelty, the slot pool against lock-step episodes, correlated PM, 1 vs all devices) "
                           "from a source checkout")
    rp = sub.add_parser("reproduce", help="the reproduction study: the paper's claims and the "
                        "ablations over seeds, at one env-step budget per problem")
    rp.add_argument("--quick", action="store_true", help="small sizes (minutes): a smoke run, not evidence")
    rp.add_argument("--out", default=None, help="folder for reproduction.md/.html/.json "
                    "(default runs/reproduction[-quick])")
    rp.add_argument("--models", nargs="+", default=None, help="subset of the four problems")
    rp.add_argument("--groups", nargs="+", default=None, choices=GROUPS, help="subset of the study's groups")
    rp.add_argument("--seed", type=int, default=2026, help="study seed (default 2026; the defaults were chosen on others)")
    rp.add_argument("--no-progress", action="store_true")
    rp.set_defaults(func=reproduce_command)

    bench.add_argument("--quick", action="store_true", help="fewer repetitions")
    bench.set_defaults(func=bench_command)


class Parser(argparse.ArgumentParser):
    """argparse, with its errors on one line (no usage block): exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (--help lists the options)\n")


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(
        prog="cameo-mcmc",
        description="Sample many optimal RL policies with Metropolis-Hastings (CAMEO).",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    for add in (_demo_parser, _run_parser, _results_parsers, _tune_parser, _tools_parsers):
        add(sub)
    return ap


def compilation_cache() -> str | None:
    """The command line keeps XLA's compiled programs between runs in JAX's persistent
    compilation cache (keyed by the program, the jax and XLA versions and flags, so never
    stale): a second run of a job skips most of its compilations (docs/benchmarks.md). The
    folder is ``$JAX_COMPILATION_CACHE_DIR`` where set (empty: no cache; jax reads it itself),
    else ``$XDG_CACHE_HOME/cameo-mcmc/jax`` (``~/.cache/cameo-mcmc/jax``), none where that folder
    cannot be made. Returns the folder."""
    if "JAX_COMPILATION_CACHE_DIR" in os.environ:
        return os.environ["JAX_COMPILATION_CACHE_DIR"] or None
    import jax

    if jax.config.jax_compilation_cache_dir:  # set by the caller's own code
        return jax.config.jax_compilation_cache_dir
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    path = os.path.join(base, "cameo-mcmc", "jax")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:  # an unwritable cache folder: run without the cache, as before it existed
        return None
    jax.config.update("jax_compilation_cache_dir", path)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # --help (0) or a parse error (2, one line already printed)
        return int(e.code or 0)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    seed = getattr(args, "seed", 0)
    if seed is not None and not 0 <= seed < 2**63:
        return fail(f"--seed must be an integer >= 0 (a run's seed is what reproduces it), got {seed}")
    for name in ("chains", "episodes", "steps", "num_levels", "rounds", "checkpoint_every", "max_policies",
                 "thetas", "repeats"):
        value = getattr(args, name, 1)
        if value is not None and value < 1:
            return fail(f"{flag_of(name)} must be >= 1")
    compilation_cache()
    try:
        return args.func(args)
    except (CLIError, ValueError) as e:  # the library's ValueErrors are its one-line input errors
        return fail(str(e))


__all__ = ["CLIError", "build_parser", "compilation_cache", "main"]
