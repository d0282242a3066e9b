"""The ``cameo-mcmc`` command line."""

from __future__ import annotations

import argparse
import os
import sys
import time


def _demo(args: argparse.Namespace) -> int:
    import jax
    import numpy as np

    import cameo_mcmc as cm

    print(f"Random policies (theta ~ N(0, I)), {args.chains} x {args.episodes} episodes per env, "
          f"jax {jax.__version__} on {jax.devices()[0].platform}")
    header = f"{'env':10} {'episodes':>8} {'mean return':>12} {'mean length':>12} {'env-steps/s':>12}"
    print(header)
    print("-" * len(header))
    for name in cm.envs.NAMES:
        env = cm.envs.make(name)
        policy = cm.MLPPolicy.for_env(env)
        thetas = jax.vmap(policy.init)(jax.random.split(jax.random.key(args.seed), args.chains))
        run = jax.jit(jax.vmap(lambda th, k: cm.rollout(env, policy, th, k, args.episodes)))
        keys = jax.random.split(jax.random.key(args.seed + 1), args.chains)
        jax.block_until_ready(run(thetas, keys))  # compile
        t0 = time.perf_counter()
        tr = jax.block_until_ready(run(thetas, keys))
        dt = time.perf_counter() - t0
        steps = int(tr.mask.sum())
        print(f"{name:10} {args.chains * args.episodes:8d} {float(np.mean(tr.returns())):12.2f} "
              f"{steps / (args.chains * args.episodes):12.1f} {steps / dt:12.3g}")
    return 0


KERNELS = ("cameo", "mcwm", "pm", "pt-pm", "pt-mcwm", "pt-cameo")  # models.model.KERNELS
TEMPERING_FLAGS = ("num_levels", "reference", "rounds")
HYPER_FLAGS = ("sigma", "temperature", "num_episodes", "gamma", "mu", "evaluation", "freeze_after",
               "curiosity_weight", "correlation")
CAMEO_FLAGS = ("mu", "evaluation", "freeze_after", "curiosity_weight", "aggregation")


class CLIError(Exception):
    """Bad input: one line on stderr, exit status 2."""


def _fail(message: str) -> int:
    print(f"cameo-mcmc: error: {message}", file=sys.stderr)
    return 2


def _model(name: str, preset: str = "default", prior: str | None = None, pit: str | None = None):
    from cameo_mcmc import models

    if name not in models.NAMES:
        raise CLIError(f"unknown model {name!r}; choose from {', '.join(models.NAMES)}")
    kw = {}
    if pit is not None:
        if name not in ("cliff", "gridworld"):
            raise CLIError(f"--pit is a grid option (cliff, gridworld), not one of {name}")
        kw["pit"] = pit
    try:
        return models.get(name, preset=preset, prior=prior, **kw)
    except ValueError as e:
        raise CLIError(str(e)) from None


def _flag(name: str) -> str:
    return "--" + {"num_levels": "levels", "rounds": "adapt-rounds"}.get(name, name).replace("_", "-")


def _kernel_hyper(model, kernel: str, hyper: dict) -> dict:
    """The flags given (not None), checked against the kernel (pt-X takes X's flags)."""
    hyper = {k: v for k, v in hyper.items() if v is not None}
    base = kernel[3:] if kernel.startswith("pt-") else kernel
    if base == "cameo" and "aggregation" in hyper:
        hyper["curiosity"] = {**(model.defaults.get("curiosity") or {}),
                              "aggregation": hyper.pop("aggregation")}
    for k in CAMEO_FLAGS if base != "cameo" else ():
        if k in hyper:
            raise CLIError(f"{_flag(k)} is a CAMEO option, not one of {kernel}")
    if "correlation" in hyper and kernel != "pm":
        raise CLIError(f"--correlation is the exact pseudo-marginal kernel's (--kernel pm), not {kernel}'s")
    for k in TEMPERING_FLAGS if base == kernel else ():
        if k in hyper:
            raise CLIError(f"{_flag(k)} is a parallel-tempering option (--kernel pt-pm|pt-mcwm|pt-cameo)")
    return hyper


def _algorithm(model, kernel: str, hyper: dict):
    return model.algorithm(kernel, **_kernel_hyper(model, kernel, hyper))


def _env_steps(idata) -> int:
    return int(idata.sample_stats["env_steps"].values.sum())


def _print_summary(idata, model) -> None:
    import json

    import pandas as pd

    from cameo_mcmc.diagnostics import moving_target_note, summary_table

    attrs = idata.posterior.attrs
    print(f"{attrs['kernel']} on {attrs['model']}: {attrs['num_chains']} chains x "
          f"{attrs['num_steps']} steps, {_env_steps(idata):,} env steps, "
          f"{float(attrs['wall_time_s']):.1f} s (compilation included)")
    print(f"hyperparameters: {attrs['hyperparameters']}")
    acc = idata.sample_stats["is_accepted"].values
    ret = idata.posterior["mean_return"].values
    header = f"{'chain':>5} {'acceptance':>10} {'retained':>8} {'final return':>12} {'best return':>11}"
    print(header)
    print("-" * len(header))
    for c in range(acc.shape[0]):
        print(f"{c:5d} {acc[c].mean():10.3f} {int(acc[c].sum()):8d} {ret[c, -1]:12.2f} {ret[c].max():11.2f}")
    table = summary_table(idata)[["mean", "sd", "mcse_mean", "ess_bulk", "ess_tail", "r_hat", "flag"]]
    with pd.option_context("display.width", 120, "display.precision", 3):
        print(table.to_string())
    note = moving_target_note(idata)
    if note:
        print(f"note: {note}")
    from cameo_mcmc.diagnostics.summary import round_trips, tempering_table

    levels = tempering_table(idata)
    if len(levels):
        print("parallel tempering: levels (mean over chains and draws; swap rate of the pair "
              "level, level + 1)")
        with pd.option_context("display.width", 120, "display.precision", 3):
            print(levels.to_string())
        print(f"round trips per chain: {round_trips(idata).tolist()}; ladder adapted in "
              f"{int(attrs.get('adaptation_env_steps', 0)):,} env steps (not in the draws)")
    from cameo_mcmc.diagnostics.report import chain_finals, goal_paths_table

    seed = attrs.get("seed")
    finals = chain_finals(idata, model, seed=int(seed) if str(seed).lstrip("-").isdigit() else 0)
    temperature = json.loads(attrs.get("hyperparameters", "{}")).get("temperature")
    print(f"final policy of each chain on 100 fresh episodes (solved: mean return >= "
          f"{model.solved_threshold:g}; T = {temperature})")
    with pd.option_context("display.width", 120, "display.precision", 3):
        print(finals.to_string())
    print(f"solved in mean: {int(finals['solved_in_mean'].sum())}/{len(finals)} chains; "
          f"in their best episode: {int(finals['solved_best_episode'].sum())}/{len(finals)}")
    if "greedy_path" in finals:
        paths = goal_paths_table(model.env, finals.attrs["paths"])
        print("goal paths of the final policies:" + ("" if len(paths) else " none"))
        if len(paths):
            print(paths.to_string(index=False))


def _print_noise(idata, model, seed: int) -> None:
    """The sd of log U_N at the chains' final theta against the efficient range (issue 12.3)."""
    import json

    import jax
    import numpy as np

    from cameo_mcmc.tuning import EFFICIENT_SD, log_estimate_sd_model

    used = json.loads(idata.posterior.attrs.get("hyperparameters", "{}"))
    n, t = int(used.get("num_episodes", model.defaults["num_episodes"])), float(used.get("temperature", 1.0))
    final = idata.posterior["theta"].values[:, -1]
    repeats = max(16, 100 // n)  # a pool of 100 episodes (the final policies' size) when N <= 6
    sd = log_estimate_sd_model(model, final, jax.random.fold_in(jax.random.key(seed), 7), (n,), repeats,
                               temperature=t, gamma=float(used.get("gamma", 1.0)), pool_episodes=100)[0]
    lo, hi = EFFICIENT_SD
    print(f"estimator noise: sd of log U_N (N = {n}, T = {t:g}) at the chains' final theta over {repeats} "
          f"fresh estimates: median {np.median(sd):.3g} (min {sd.min():.3g}, max {sd.max():.3g}); "
          f"the efficient range (Doucet et al. 2015) is {lo:g}-{hi:g}")
    if np.median(sd) > 2 * hi:
        print(f"warning: far above the efficient range: an exact pseudo-marginal chain sticks after a "
              f"lucky over-estimate. `cameo-mcmc tune {model.name}` measures the sd against N; when it "
              f"does not fall with N (returns spread over many units of T) raise T or use --correlation")
    elif np.median(sd) < lo / 2:
        print(f"note: far below the efficient range: fewer episodes per estimate would do "
              f"(`cameo-mcmc tune {model.name}`)")


def _tune(args: argparse.Namespace) -> int:
    import jax
    import numpy as np

    from cameo_mcmc.tuning import tune_num_episodes

    if args.run:
        _, idata = _load_run(args.run)
        from cameo_mcmc.diagnostics import model_from_idata

        model = model_from_idata(idata)
        if model is None or model.name != args.model:
            raise CLIError(f"--run {args.run} is not a run of {args.model}")
        where = f"retained policies of {args.run}"
    else:
        model = _model(args.model, args.preset, args.prior, args.pit)
        print(f"a short MCwM run ({args.chains} chains x {args.steps} steps, the model's defaults) "
              f"for representative theta", flush=True)
        idata = _sample(model, "mcwm", {}, args.chains, args.steps, args.seed, False)
        where = "the second half of that run"
    theta = idata.posterior["theta"].values
    half = theta[:, theta.shape[1] // 2:].reshape(-1, theta.shape[-1])
    thetas = half[np.linspace(0, len(half) - 1, min(args.thetas, len(half))).astype(int)]
    temperature = args.temperature if args.temperature is not None else model.defaults["temperature"]
    try:
        choice = tune_num_episodes(model, thetas, rng_key=jax.random.key(args.seed), candidates=args.candidates,
                                   num_repeats=args.repeats, temperature=temperature)
    except ValueError as e:
        raise CLIError(str(e)) from None
    lo, hi = choice.target_sd
    print(f"sd of log U_N over {args.repeats} independent estimates at {len(thetas)} theta from {where} "
          f"(T = {temperature:g}); efficient range {lo:g}-{hi:g} (Doucet et al. 2015)")
    print(choice.table().to_string(float_format=lambda v: f"{v:.3g}"))
    if choice.reached:
        print(f"chosen N = {choice.num_episodes}: the smallest with median sd <= {hi:g} "
              f"(the model's default is {model.defaults['num_episodes']})")
    else:
        print(f"no candidate reaches sd <= {hi:g}: the returns spread over many units of T, so the "
              f"log-estimate tracks the best of N episodes and more episodes do not calm it; raise T, "
              f"or score theta and theta' with common random numbers (--kernel pm --correlation RHO). "
              f"Largest candidate: N = {choice.num_episodes}")
    return 0


def _sample(model, kernel: str, hyper: dict, chains: int, steps: int | None, seed: int,
            progress: bool, budget: int | None = None, checkpoint: str | None = None,
            checkpoint_every: int | None = None):
    """Sample; with ``budget`` (env steps) run in segments until the budget is spent."""
    import jax

    import cameo_mcmc as cm
    from cameo_mcmc.diagnostics import to_inference_data

    # Bad input is found while the algorithm is built (before any sampling): a one-line
    # error, exit 2. A ValueError raised while sampling is a bug of ours: a traceback.
    if kernel.startswith("pt-") and budget is None:
        return _sample_tempered(model, kernel, hyper, chains, steps, seed, progress,
                                checkpoint, checkpoint_every)
    try:
        algorithm = _algorithm(model, kernel, hyper)
    except ValueError as e:
        raise CLIError(str(e)) from None
    if budget is None:
        steps = steps or model.defaults["num_steps"]
        try:
            result = cm.sample(algorithm, jax.random.key(seed), num_chains=chains, num_steps=steps,
                               progress=progress, checkpoint=checkpoint, checkpoint_every=checkpoint_every)
        except ValueError as e:
            if checkpoint is not None and "checkpoint" in str(e):  # a foreign or truncated file
                raise CLIError(str(e)) from None
            raise
        return to_inference_data(result, model, seed=seed)
    return _sample_budget(algorithm, model, chains, seed, budget, progress)


def _sample_tempered(model, kernel, hyper, chains, steps, seed, progress, checkpoint=None,
                     checkpoint_every=None):
    """Adapt the ladder, then sample on it (``tempering.sample_tempered``); the options not
    given come from ``model.defaults["tempering"]``."""
    import jax

    from cameo_mcmc.diagnostics import to_inference_data
    from cameo_mcmc.tempering import sample_tempered, tempered

    hyper = _kernel_hyper(model, kernel, hyper)
    opts = dict(model.defaults.get("tempering", {}))
    steps = steps or opts.pop("num_steps", None) or model.defaults["num_steps"]
    opts.pop("num_steps", None)
    for k in TEMPERING_FLAGS:
        if k in hyper:
            opts[k] = hyper.pop(k)
    if opts.get("reference") in ("none", "None"):
        opts["reference"] = None
    try:  # validate every option before the adaptation runs
        kw = {**opts, **hyper}
        tempered(model, kernel[3:], **{k: v for k, v in kw.items() if k != "rounds"})
    except (ValueError, TypeError) as e:
        raise CLIError(str(e)) from None
    result = sample_tempered(model, jax.random.key(seed), kernel=kernel[3:], num_chains=chains,
                             num_steps=steps, progress=progress, checkpoint=checkpoint,
                             checkpoint_every=checkpoint_every, **{**opts, **hyper})
    return to_inference_data(result, model, seed=seed)


def _sample_budget(algorithm, model, chains, seed, budget, progress):
    import jax

    import cameo_mcmc as cm
    from cameo_mcmc.diagnostics import to_inference_data

    result = cm.sample_budget(algorithm, jax.random.key(seed), num_chains=chains, budget=budget,
                              progress=progress)
    return to_inference_data(result, model, seed=seed)


RUN_FILE = "run.json"  # a checkpointed run's arguments, for --resume
RUN_ARGS = ("model", "kernel", "preset", "prior", "pit", "chains", "steps", "seed", "no_compare",
            "checkpoint_every") + HYPER_FLAGS + ("aggregation",) + TEMPERING_FLAGS


def _resume_args(args: argparse.Namespace) -> argparse.Namespace:
    """``run --resume DIR``: the arguments the run was started with (DIR/run.json)."""
    import json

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


def _run(args: argparse.Namespace) -> int:
    import json

    from cameo_mcmc.diagnostics import report, save

    if args.resume:
        if args.model is not None:
            raise CLIError("--resume DIR takes the run's own arguments: give no MODEL")
        args = _resume_args(args)
    elif args.model is None:
        raise CLIError("give a MODEL (cartpole, acrobot, cliff, gridworld) or --resume DIR")
    model = _model(args.model, args.preset, args.prior, args.pit)
    hyper = {k: getattr(args, k) for k in HYPER_FLAGS + ("aggregation",) + TEMPERING_FLAGS}
    kernel = args.kernel or model.defaults.get("kernel", "cameo")
    _validate(model, kernel, hyper)
    out = args.out or os.path.join("runs", f"{model.name}-{kernel}")
    _check_output_folder(out, args.force)
    checkpoint = None
    if args.checkpoint_every is not None:
        checkpoint = out
        if not args.resume:
            os.makedirs(out, exist_ok=True)
            with open(os.path.join(out, RUN_FILE), "w") as f:
                json.dump({k: getattr(args, k) for k in RUN_ARGS}, f, indent=1)
    idata = _sample(model, kernel, hyper, args.chains, args.steps, args.seed, not args.no_progress,
                    checkpoint=checkpoint, checkpoint_every=args.checkpoint_every)
    _print_summary(idata, model)
    _print_noise(idata, model, args.seed)
    comparison, summary = None, None
    if kernel != "mcwm" and not args.no_compare:
        import pandas as pd

        from cameo_mcmc.diagnostics.report import behaviour_summary, comparison_row, comparison_table

        budget = _env_steps(idata) + int(idata.posterior.attrs.get("adaptation_env_steps", 0))
        used = json.loads(idata.posterior.attrs.get("hyperparameters", "{}"))  # the run's, defaults included
        shared = {k: used.get(k, hyper[k]) for k in ("sigma", "temperature", "num_episodes", "gamma")}
        summary = behaviour_summary(idata, model, seed=args.seed)  # the report's too
        comparison = [comparison_row(idata, model, seed=args.seed, summary=summary)]
        baselines = ["mcwm"]
        if kernel.startswith("pt-") and kernel != "pt-mcwm":  # the same kernel at one temperature
            baselines.insert(0, kernel[3:])
        for base in baselines:
            label = {"mcwm": "MCwM", "pm": "exact PM", "cameo": "CAMEO"}[base]
            print(f"{label} with the same budget ({budget:,} env steps, ladder adaptation included) "
                  f"for the report's comparison table")
            given = shared if base == "mcwm" else {
                **{k: v for k, v in hyper.items() if k not in TEMPERING_FLAGS}, **shared}
            baseline = _sample(model, base, given, args.chains, None, args.seed, False, budget=budget)
            comparison.append(comparison_row(baseline, model, seed=args.seed))
        with pd.option_context("display.width", 160, "display.precision", 3):
            print(comparison_table(comparison).to_string(index=False))
    samples = save(idata, os.path.join(out, "samples.nc"))
    html = report(idata, os.path.join(out, "report.html"), seed=args.seed, comparison=comparison,
                  summary=summary)
    print(f"wrote {samples} and {html}")
    return 0


def _validate(model, kernel: str, hyper: dict) -> None:
    """Build the algorithm once (no tracing) so that bad options fail before anything runs."""
    try:
        given = _kernel_hyper(model, kernel, hyper)
        if kernel.startswith("pt-"):
            given.pop("rounds", None)
        model.algorithm(kernel, **given)
    except ValueError as e:
        raise CLIError(str(e)) from None


def _check_output_folder(out: str, force: bool) -> None:
    """Before sampling: ``out`` must be a folder we can write, and must not hold a run
    unless ``--force`` (a run is never overwritten silently, nor lost to a late error)."""
    if os.path.exists(out) and not os.path.isdir(out):
        raise CLIError(f"--out {out} is a file, not a folder")
    existing = [f for f in ("samples.nc", "report.html") if os.path.exists(os.path.join(out, f))]
    if existing and not force:
        raise CLIError(f"{out} already holds a run ({', '.join(existing)}); pass --force to "
                       f"overwrite it or choose another --out")
    parent = os.path.abspath(out)
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent) or not os.access(parent, os.W_OK | os.X_OK):
        raise CLIError(f"--out {out}: cannot create or write in {parent}")


def _load_run(path: str):
    """A run folder (with samples.nc) or a samples file -> (path of the file, InferenceData)."""
    from cameo_mcmc.diagnostics import load

    nc = os.path.join(path, "samples.nc") if os.path.isdir(path) else path
    if os.path.isdir(path) and not os.path.exists(nc):
        raise CLIError(f"run folder {path} has no samples.nc")
    try:
        return nc, load(nc)
    except ValueError as e:
        raise CLIError(str(e)) from None


def _report(args: argparse.Namespace) -> int:
    from cameo_mcmc.diagnostics import model_from_idata, report

    nc, idata = _load_run(args.run)
    out = args.out or os.path.join(os.path.dirname(os.path.abspath(nc)), "report.html")
    model = model_from_idata(idata)
    if model is not None:
        _print_summary(idata, model)
    print(f"wrote {report(idata, out)}")
    return 0


def _export(args: argparse.Namespace) -> int:
    import cameo_mcmc as cm
    from cameo_mcmc.diagnostics import model_from_idata

    _, idata = _load_run(args.run)
    model = model_from_idata(idata)
    if model is None:
        raise CLIError(f"{args.run}: the run's model is not one of cameo_mcmc.models")
    if os.path.isdir(args.out):
        raise CLIError(f"--out {args.out} is a folder; give the portfolio's file name (e.g. portfolio.nc)")
    try:
        ds = cm.portfolio(idata, model, solved=args.solved, distinct=args.distinct,
                          min_distance=args.min_distance, num_episodes=args.episodes,
                          burn_in=args.burn_in, max_policies=args.max_policies, seed=args.seed)
    except ValueError as e:
        raise CLIError(str(e)) from None
    a = ds.attrs
    print(f"{a['candidates']} retained policies scored on {a['num_episodes']} fresh episodes each "
          f"({a['candidates_solved']} solve in mean); {ds.sizes['policy']} distinct by "
          f"{a['distinct']}{' among the solved' if args.solved else ''}:")
    cols = [c for c in ("chain", "draw", "mean_return", "q05", "cvar10", "failure_prob", "path_length",
                        "solved", "path") if c in ds]
    if ds.sizes["policy"]:
        print(ds[cols].to_dataframe().drop(columns=["param"], errors="ignore").to_string(
            float_format=lambda v: f"{v:.3g}"))
    print(f"wrote {cm.save_portfolio(ds, args.out)} (cameo_mcmc.load_policy(FILE, i) -> policy(obs) -> action)")
    return 0


def _compare(args: argparse.Namespace) -> int:
    import json

    from cameo_mcmc.diagnostics import report, save
    from cameo_mcmc.diagnostics.report import comparison_row

    models_ = [_model(name) for name in args.models]
    if args.budget is not None and args.budget < 1:
        raise CLIError("--budget must be >= 1 env step")
    rows = []
    for model in models_:
        budget = args.budget or _default_budget(model, args.chains)
        one_step = _one_step_cost(model, args.chains)
        if budget < one_step:
            raise CLIError(f"--budget {budget} is smaller than one step on {model.name} "
                           f"(~{one_step} env steps for {args.chains} chains)")
        runs = {}
        for kernel in ("cameo", "mcwm"):
            idata = _sample(model, kernel, {}, args.chains, None, args.seed, not args.no_progress,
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

    from cameo_mcmc.diagnostics.report import comparison_table

    table = comparison_table(rows)
    with pd.option_context("display.width", 160, "display.precision", 3):
        print(table.to_string(index=False))
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        table.to_csv(os.path.join(args.out, "compare.csv"), index=False)
        with open(os.path.join(args.out, "compare.json"), "w") as f:
            json.dump(rows, f, indent=1, default=float)
        print(f"wrote {os.path.join(args.out, 'compare.csv')}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from cameo_mcmc import models
    from cameo_mcmc.reproduce import GROUPS, reproduce

    names = tuple(args.models or models.NAMES)
    for n in names:
        if n not in models.NAMES:
            raise CLIError(f"unknown model {n!r}; choose from {', '.join(models.NAMES)}")
    groups = tuple(args.groups or GROUPS)
    for g in groups:
        if g not in GROUPS:
            raise CLIError(f"unknown group {g!r}; choose from {', '.join(GROUPS)}")
    out = args.out or os.path.join("runs", "reproduction-quick" if args.quick else "reproduction")
    if os.path.exists(out) and not os.path.isdir(out):
        raise CLIError(f"--out {out} exists and is not a folder")
    import shlex

    command = "cameo-mcmc " + shlex.join(args.argv)
    paths = reproduce(out, quick=args.quick, seed=args.seed, models_=names, groups=groups,
                      command=command, progress=not args.no_progress)
    with open(paths["reproduction.md"]) as f:
        text = f.read()
    print(text[text.index("## The paper's claims"):text.index("## All variants")].strip())
    print(f"wrote {paths['reproduction.md']} and {paths['reproduction.html']}")
    return 0


def _default_budget(model, chains: int) -> int:
    """About the default number of MCwM steps' worth of env steps."""
    return int(_one_step_cost(model, chains) * model.defaults["num_steps"] / 4)


def _one_step_cost(model, chains: int) -> int:
    """A rough env-step cost of one MCwM step (2N episodes of prior-draw length)."""
    import jax

    import cameo_mcmc as cm

    theta = model.policy.init(jax.random.key(0))
    traj = cm.rollout(model.env, model.policy, theta, jax.random.key(1), model.defaults["num_episodes"])
    return int(2 * chains * int(traj.lengths.sum()))


def _bench(args: argparse.Namespace) -> int:
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    scripts = [os.path.join(root, "benchmarks", f) for f in ("rollouts.py", "mh_step.py", "correlated_pm.py", "devices.py")]
    if not all(os.path.exists(p) for p in scripts):
        raise CLIError("the benchmarks/ folder is not next to the package (run from a source checkout)")
    for p in scripts:
        print(f"== {os.path.relpath(p, root)}", flush=True)
        rc = subprocess.call([sys.executable, p] + (["--quick"] if args.quick else []))
        if rc:
            return rc
    return 0


def _hyper_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sigma", type=float, default=None, help="proposal scale sigma_p")
    p.add_argument("--temperature", type=float, default=None, help="T in exp(R / T)")
    p.add_argument("--num-episodes", dest="num_episodes", type=int, default=None, help="N")
    p.add_argument("--gamma", type=float, default=None, help="discount factor")
    p.add_argument("--mu", type=float, default=None, help="CAMEO: weight of the extrinsic return")
    p.add_argument("--evaluation", choices=("rollout", "bootstrap", "td"), default=None,
                   help="CAMEO: how the proposal is scored")
    p.add_argument("--freeze-after", dest="freeze_after", type=int, default=None,
                   help="CAMEO: stop training the curiosity network after this step")
    p.add_argument("--curiosity-weight", dest="curiosity_weight", type=float, default=None,
                   help="CAMEO: lambda in R = mu G + lambda L (default: the preset's; paper: 1 - mu)")
    p.add_argument("--aggregation", choices=("mean", "sum", "standardised"), default=None,
                   help="CAMEO: how Phi's per-step errors make L")
    p.add_argument("--correlation", type=float, default=None,
                   help="pm: rho in [0, 1) of the correlated pseudo-marginal kernel (episodes' action "
                        "uniforms moved by Crank-Nicolson; default: uncorrelated)")
    p.add_argument("--preset", choices=("default", "paper"), default="default",
                   help="the model's preset: default (the study's best) or paper (the paper as we read it)")
    p.add_argument("--prior", default=None, help="box, box:WIDTH, normal:SCALE or flat (default: the preset's)")
    p.add_argument("--pit", choices=("terminal", "restart"), default=None,
                   help="grids: a hazard ends the episode, or sends back to the start (default: the preset's)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="cameo-mcmc",
        description="Sample many optimal RL policies with Metropolis-Hastings (CAMEO).",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="roll out random policies on the four environments")
    demo.add_argument("--chains", type=int, default=8, help="policies per env (default 8)")
    demo.add_argument("--episodes", type=int, default=20, help="episodes per policy (default 20)")
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(func=_demo)

    run = sub.add_parser("run", help="sample a model, print a summary, write samples.nc and report.html")
    run.add_argument("model", nargs="?", default=None, help="cartpole, acrobot, cliff or gridworld")
    run.add_argument("--kernel", choices=KERNELS, default=None,
                     help="cameo (Algorithm 2), mcwm (Algorithm 1), pm (exact pseudo-marginal), or "
                          "non-reversible parallel tempering over one of them (pt-pm, pt-mcwm, pt-cameo); "
                          "default: the model's (models.get(MODEL).defaults['kernel'], chosen by the "
                          "reproduction study)")
    run.add_argument("--levels", dest="num_levels", type=int, default=None,
                     help="pt-*: number of temperature levels (default: the model's)")
    run.add_argument("--reference", default=None,
                     help="pt-*: proper reference q at the hot end, e.g. normal:1, or none "
                          "(default: the model's)")
    run.add_argument("--adapt-rounds", dest="rounds", type=int, default=None,
                     help="pt-*: preliminary rounds that adapt the ladder (default: the model's)")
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
    _hyper_flags(run)
    run.add_argument("--no-compare", action="store_true",
                     help="skip the MCwM run with the same env-step budget for the report's table")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.set_defaults(func=_run)

    rep = sub.add_parser("report", help="rebuild report.html from a saved run")
    rep.add_argument("run", help="a run folder (with samples.nc) or a samples NetCDF file")
    rep.add_argument("--out", default=None, help="where to write the report (default: next to the samples)")
    rep.set_defaults(func=_report)

    ex = sub.add_parser("export", help="the distinct retained policies of a run, with their risk "
                        "profiles, as a NetCDF portfolio (cameo_mcmc.load_policy replays them)")
    ex.add_argument("run", help="a run folder (with samples.nc) or a samples NetCDF file")
    ex.add_argument("--out", required=True, help="the portfolio file to write (NetCDF)")
    ex.add_argument("--solved", action="store_true", help="only policies that solve the task in mean")
    ex.add_argument("--distinct", choices=("path", "visits", "theta", "none"), default=None,
                    help="one policy per greedy path (grids' default), per visitation law at "
                         "Jensen-Shannon distance >= --min-distance (control tasks' default), per theta, or all")
    ex.add_argument("--min-distance", dest="min_distance", type=float, default=0.2,
                    help="--distinct visits: the smallest JS distance between kept policies (default 0.2)")
    ex.add_argument("--episodes", type=int, default=100, help="fresh episodes per policy (default 100)")
    ex.add_argument("--burn-in", dest="burn_in", type=float, default=0.5,
                    help="fraction of the draws discarded (default 0.5)")
    ex.add_argument("--max-policies", dest="max_policies", type=int, default=None)
    ex.add_argument("--seed", type=int, default=0, help="seed of the evaluation episodes")
    ex.set_defaults(func=_export)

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
    tn.add_argument("--preset", choices=("default", "paper"), default="default")
    tn.add_argument("--prior", default=None)
    tn.add_argument("--pit", choices=("terminal", "restart"), default=None)
    tn.add_argument("--seed", type=int, default=0)
    tn.set_defaults(func=_tune)

    cmp_ = sub.add_parser("compare", help="CAMEO against MCwM with the same env-step budget")
    cmp_.add_argument("models", nargs="+", help="one or more models")
    cmp_.add_argument("--budget", type=int, default=None,
                      help="env steps per kernel and model (default: about a quarter of the model's "
                           "default MCwM run)")
    cmp_.add_argument("--chains", type=int, default=4)
    cmp_.add_argument("--seed", type=int, default=0)
    cmp_.add_argument("--out", default=None, help="folder for compare.csv/json and per-run reports")
    cmp_.add_argument("--no-progress", action="store_true")
    cmp_.set_defaults(func=_compare)

    bench = sub.add_parser("bench", help="run the benchmarks (rollouts, MH steps, correlated PM, 1 vs all devices) from a source checkout")
    rp = sub.add_parser("reproduce", help="the reproduction study: the paper's claims and the "
                        "ablations over seeds, at one env-step budget per problem")
    rp.add_argument("--quick", action="store_true", help="small sizes (minutes): a smoke run, not evidence")
    rp.add_argument("--out", default=None, help="folder for reproduction.md/.html/.json "
                    "(default runs/reproduction[-quick])")
    rp.add_argument("--models", nargs="+", default=None, help="subset of the four problems")
    rp.add_argument("--groups", nargs="+", default=None, help="subset of: paper default ablation tempering")
    rp.add_argument("--seed", type=int, default=2026, help="study seed (default 2026; defaults were tuned on 0-3)")
    rp.add_argument("--no-progress", action="store_true")
    rp.set_defaults(func=_reproduce)

    bench.add_argument("--quick", action="store_true", help="fewer repetitions")
    bench.set_defaults(func=_bench)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    seed = getattr(args, "seed", 0)
    if seed is not None and not 0 <= seed < 2**63:
        return _fail(f"--seed must be an integer >= 0 (a run's seed is what reproduces it), got {seed}")
    for name in ("chains", "episodes", "steps", "num_levels", "rounds", "checkpoint_every", "max_policies",
                 "thetas", "repeats"):
        value = getattr(args, name, 1)
        if value is not None and value < 1:
            return _fail(f"{_flag(name)} must be >= 1")
    try:
        return args.func(args)
    except CLIError as e:
        return _fail(str(e))


if __name__ == "__main__":
    sys.exit(main())
