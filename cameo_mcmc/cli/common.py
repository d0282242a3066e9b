"""Shared by the commands: errors, models, kernels' flags, sampling and the printed summary."""

from __future__ import annotations

import os
import sys
import tempfile

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics import load, moving_target_note, summary_table, to_inference_data, validated_best
from cameo_mcmc.diagnostics.retained import chain_finals, default_burn_in, goal_paths_table
from cameo_mcmc.diagnostics.summary import acceptance, round_trips, tempering_table
from cameo_mcmc.kernels.tempered_model import tempered
from cameo_mcmc.sampling.ladder_adaptation import check_level_acceptance, sample_tempered
from cameo_mcmc.kernels import options, specs
from cameo_mcmc.sampling import phases

TEMPERING_FLAGS = options.names(ladder=True)  # the ladder's (kernels.options)
HYPER_FLAGS = options.names(ladder=False)  # every other kernel flag


COUNT_FLAGS = {"curiosity_bins": "bins", "curiosity_bits": "bits"}  # -> curiosity_options of counts


class CLIError(Exception):
    """Bad input: one line on stderr, exit status 2."""


def fail(message: str) -> int:
    print(f"cameo-mcmc: error: {message}", file=sys.stderr)
    return 2


def env_params(pairs: list[str] | None) -> dict:
    """``--env-param KEY=VALUE`` pairs; a VALUE is read as JSON (10, 0.5, true), else as a string."""
    import json

    out = {}
    for pair in pairs or ():
        key, sep, value = str(pair).partition("=")
        if not sep or not key.strip():
            raise CLIError(f"--env-param takes KEY=VALUE, got {pair!r}")
        try:
            out[key.strip()] = json.loads(value)
        except ValueError:
            out[key.strip()] = value
    return out


def get_model(name: str, preset: str = "default", prior: str | None = None, pit: str | None = None,
              solved_threshold: float | None = None, params: list[str] | None = None):
    for prefix, build in ((models.GYMNAX_PREFIX, models.gymnax_model), (models.BRAX_PREFIX, models.brax_model)):
        if not name.startswith(prefix):
            continue
        if pit is not None or preset != "default":
            raise CLIError(f"--pit and --preset are the paper's tasks' options, not a {prefix[:-1]} environment's")
        try:
            return build(name[len(prefix):], solved_threshold=solved_threshold, prior=prior or "normal:1",
                         **env_params(params))
        except ValueError as e:
            raise CLIError(str(e)) from None
    if solved_threshold is not None:
        raise CLIError("--solved-threshold is for a gymnax:NAME or brax:NAME model (ours have their own)")
    if params:
        raise CLIError("--env-param is for a gymnax:NAME or brax:NAME model (the paper's tasks take --pit, --preset)")
    if name not in models.ALL_NAMES:
        raise CLIError(f"unknown model {name!r}; choose from {', '.join(models.ALL_NAMES)}, gymnax:NAME or brax:NAME")
    kw = {}
    if pit is not None:
        if name not in ("cliff", "gridworld"):
            raise CLIError(f"--pit is a grid option (cliff, gridworld), not one of {name}")
        kw["pit"] = pit
    try:
        return models.get(name, preset=preset, prior=prior, **kw)
    except ValueError as e:
        raise CLIError(str(e)) from None


flag_of = options.flag_of


# flags that set another hyperparameter than their name (kernels.options): the counts' grid and
# SimHash bits are curiosity_options of "counts", --aggregation is the paper's Phi's (a Curiosity's)
FLAG_HYPER = {o.name: o.sets for o in options.OPTIONS if o.sets not in (None, options.LADDER)}
LADDER_ROUNDS = tuple(o.name for o in options.OPTIONS if o.sets == options.LADDER)  # the ladder adaptation's


def kernel_hyper(model, kernel: str, hyper: dict) -> dict:
    """The flags given (not None), checked against the kernel's spec (``kernels.specs``): a flag
    the kernel does not take is one line naming the kernels that take it."""
    hyper = {k: v for k, v in hyper.items() if v is not None}
    try:
        spec = specs.get(kernel)
    except ValueError as e:
        raise CLIError(str(e)) from None
    ladder = "num_levels" in spec.hyperparameters
    takes = spec.hyperparameters + (LADDER_ROUNDS if ladder else ())
    for k in hyper:
        name = FLAG_HYPER.get(k, k)
        if name not in takes:
            whose = [s.name for s in specs.SPECS.values() if "num_levels" in s.hyperparameters] \
                if name in LADDER_ROUNDS else specs.owners(name, kernel)
            raise CLIError(f"{flag_of(k)} is not an option of --kernel {kernel}"
                           + (f" (it is an option of --kernel {', '.join(whose)})" if whose else ""))
    if "aggregation" in hyper:  # an option of the paper's Phi: a Curiosity's, not a novelty estimator's
        if "curiosity" in hyper:
            raise CLIError("--aggregation is the paper's per-chain Phi's (--kernel cameo-paper), "
                           "not the novelty estimators' (--curiosity)")
        hyper["curiosity"] = {**(model.defaults.get("curiosity") or {}), "aggregation": hyper.pop("aggregation")}
    count = {COUNT_FLAGS[k]: hyper.pop(k) for k in list(hyper) if k in COUNT_FLAGS}
    if count:
        if hyper.get("curiosity", "counts") != "counts":
            raise CLIError("--curiosity-bins and --curiosity-bits are options of --curiosity counts")
        hyper["curiosity"] = "counts"
        hyper["curiosity_options"] = count
    return hyper


def build_algorithm(model, kernel: str, hyper: dict):
    return model.algorithm(kernel, **kernel_hyper(model, kernel, hyper))


def total_env_steps(idata) -> int:
    """Env steps of the retained draws (a warmup or an exploration phase is
    ``attrs["adaptation_env_steps"]``)."""
    return int(idata.sample_stats["env_steps"].values.sum())


def print_summary(idata, model) -> None:
    import json

    import pandas as pd

    attrs = idata.posterior.attrs
    print(f"{attrs['kernel']} on {attrs['model']}: {attrs['num_chains']} chains x "
          f"{attrs['num_steps']} steps, {total_env_steps(idata):,} env steps, "
          f"{float(attrs['wall_time_s']):.1f} s (compilation included)")
    print(f"hyperparameters: {attrs['hyperparameters']}")
    acc = idata.sample_stats["is_accepted"].values
    rates = acceptance(idata)
    ret = idata.posterior["mean_return"].values
    header = f"{'chain':>5} {'acceptance':>10} {'retained':>8} {'final return':>12} {'best return':>11}"
    print(header)
    print("-" * len(header))
    for c in range(acc.shape[0]):
        print(f"{c:5d} {rates[c]:10.3f} {int(acc[c].sum()):8d} {ret[c, -1]:12.2f} {ret[c].max():11.2f}")
    table = summary_table(idata)[["mean", "sd", "mcse_mean", "ess_bulk", "ess_tail", "r_hat", "flag"]]
    with pd.option_context("display.width", 120, "display.precision", 3):
        print(table.to_string())
    note = moving_target_note(idata)
    if note:
        print(f"note: {note}")

    levels = tempering_table(idata)
    if len(levels):
        print("parallel tempering: levels (mean over chains and draws; swap rate of the pair "
              "level, level + 1)")
        with pd.option_context("display.width", 120, "display.precision", 3):
            print(levels.to_string())
        print(f"round trips per chain: {round_trips(idata).tolist()}; ladder adapted in "
              f"{int(attrs.get('adaptation_env_steps', 0)):,} env steps (not in the draws)")

    if "smc_levels" in idata.groups():
        print_smc_levels(idata)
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
    best = validated_best(idata, model, seed=int(seed) if str(seed).lstrip("-").isdigit() else 0,
                          burn_in=default_burn_in(idata))
    what = "per goal path" if "path" in best else "of all"
    print(f"best retained policy {what}: chosen on 100 fresh episodes, scored on 100 others (the "
          f"selection mean is biased up; the validated one is not)" + ("" if len(best) else ": none"))
    if len(best):
        with pd.option_context("display.width", 140, "display.precision", 3):
            print(best.to_string(index=False))


def print_smc_levels(idata) -> None:
    """Per population: its levels, the last level's temperature, acceptance and distinct
    particles, and the log-evidence (with its spread over the populations)."""
    import pandas as pd

    from cameo_mcmc.diagnostics.smc_levels import levels_table

    table = levels_table(idata)
    print("tempered SMC: each chain a population annealed to the target, its draws the final particles")
    with pd.option_context("display.width", 160, "display.precision", 3):
        print(table.to_string())
    if len(table) > 1:
        print(f"log-evidence over populations: mean {table['log_evidence'].mean():.2f}, "
              f"sd {table['log_evidence'].std(ddof=1):.2f}")


def sample_model(model, kernel: str, hyper: dict, chains: int, steps: int | None, seed: int,
            progress: bool, budget: int | None = None, checkpoint: str | None = None,
            checkpoint_every: int | None = None):
    """Sample; with ``budget`` (env steps) run in segments until the budget is spent."""
    import jax

    # Bad input is found while the algorithm is built (before any sampling): a one-line
    # error, exit 2. A ValueError raised while sampling is a bug of ours: a traceback.
    if specs.get(kernel).driver == "sample_smc":  # checkpoints at every level (any --checkpoint-every)
        if budget is not None:  # each population its share of the env steps
            hyper = {**hyper, "max_env_steps": max(1, budget // chains)}
        return sample_smc_model(model, kernel, hyper, chains, seed, progress, checkpoint)
    if specs.get(kernel).tempers and budget is None:
        return sample_tempered_model(model, kernel, hyper, chains, steps, seed, progress,
                                checkpoint, checkpoint_every)
    try:
        algorithm = build_algorithm(model, kernel, hyper)
    except ValueError as e:
        raise CLIError(str(e)) from None
    if budget is None:
        steps = steps or model.defaults["num_steps"]
        try:  # the phases fitted to the run (or refused) before anything runs, as sample will
            phases.fit_exploration(algorithm, steps)
        except ValueError as e:
            raise CLIError(str(e)) from None
        try:
            result = cm.sample(algorithm, jax.random.key(seed), num_chains=chains, num_steps=steps,
                               progress=progress, checkpoint=checkpoint, checkpoint_every=checkpoint_every)
        except ValueError as e:
            if checkpoint is not None and "checkpoint" in str(e):  # a foreign or truncated file
                raise CLIError(str(e)) from None
            raise
        return to_inference_data(result, model, seed=seed)
    return sample_at_budget(algorithm, model, chains, seed, budget, progress)


def sample_tempered_model(model, kernel, hyper, chains, steps, seed, progress, checkpoint=None,
                     checkpoint_every=None):
    """Adapt the ladder, then sample on it (``tempering.sample_tempered``); the options not
    given come from ``model.defaults["tempering"]``."""
    import jax

    hyper = kernel_hyper(model, kernel, hyper)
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
        tempered(model, specs.get(kernel).tempers,
                 **{k: v for k, v in kw.items() if k not in ("rounds", "level_acceptance")})
    except (ValueError, TypeError) as e:
        raise CLIError(str(e)) from None
    result = sample_tempered(model, jax.random.key(seed), kernel=specs.get(kernel).tempers, num_chains=chains,
                             num_steps=steps, progress=progress, checkpoint=checkpoint,
                             checkpoint_every=checkpoint_every, **{**opts, **hyper})
    return to_inference_data(result, model, seed=seed)


def sample_smc_model(model, kernel, hyper, chains, seed, progress, checkpoint=None):
    """``chains`` independent SMC populations (``cm.sample_smc``) as InferenceData."""
    import jax

    try:
        algorithm = build_algorithm(model, kernel, hyper)
    except ValueError as e:
        raise CLIError(str(e)) from None
    try:
        result = cm.sample_smc(algorithm, jax.random.key(seed), num_populations=chains, progress=progress,
                               checkpoint=checkpoint)
    except ValueError as e:
        if checkpoint is not None and "checkpoint" in str(e):
            raise CLIError(str(e)) from None
        raise
    return to_inference_data(result, model, seed=seed)


def sample_at_budget(algorithm, model, chains, seed, budget, progress):
    """``budget`` env steps of ``algorithm`` (``cm.sample_budget``: a kernel with an exploration
    phase explores for its share of the budget, ``sampling.phases``)."""
    import jax

    result = cm.sample_budget(algorithm, jax.random.key(seed), num_chains=chains, budget=budget, segment=25,
                              progress=progress)
    return to_inference_data(result, model, seed=seed)


def validate(model, kernel: str, hyper: dict) -> None:
    """Build the algorithm once (no tracing) so that bad options fail before anything runs."""
    try:
        given = kernel_hyper(model, kernel, hyper)
        if specs.get(kernel).tempers:
            given.pop("rounds", None)
            check_level_acceptance(given.pop("level_acceptance", None), "--level-acceptance")
        model.algorithm(kernel, **given)
    except ValueError as e:
        raise CLIError(str(e)) from None


def check_output_folder(out: str, force: bool) -> None:
    """Before sampling: ``out`` must not hold a run unless ``--force`` (a run is never
    overwritten silently), and it is checked by doing: the folder is created and a probe file
    written and removed there, so whatever the system refuses is an error before any work."""
    if os.path.exists(out) and not os.path.isdir(out):
        raise CLIError(f"--out {out} is a file, not a folder")
    existing = [f for f in ("samples.nc", "report.html") if os.path.exists(os.path.join(out, f))]
    if existing and not force:
        raise CLIError(f"{out} already holds a run ({', '.join(existing)}); pass --force to "
                       f"overwrite it or choose another --out")
    try:
        os.makedirs(out, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=out)
        try:
            os.write(fd, b"cameo-mcmc")
        finally:
            os.close(fd)
            os.remove(probe)
    except OSError as e:
        raise CLIError(f"--out {out}: cannot create or write there ({e.strerror or type(e).__name__})") from None


def load_run(path: str):
    """A run folder (with samples.nc) or a samples file -> (path of the file, InferenceData)."""

    nc = os.path.join(path, "samples.nc") if os.path.isdir(path) else path
    if os.path.isdir(path) and not os.path.exists(nc):
        raise CLIError(f"run folder {path} has no samples.nc")
    try:
        return nc, load(nc)
    except ValueError as e:
        raise CLIError(str(e)) from None
