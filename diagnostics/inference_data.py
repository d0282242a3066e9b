"""Sampler output -> ``arviz.InferenceData`` (docs/design.md §5), and NetCDF files.

``posterior``: ``theta[chain, draw, param]`` (param named after the MLP's weights) and the
per-draw scalars of the chain's current point after each step: ``mean_return``,
``log_utility`` (the log-estimate the MH test used for that point), ``mean_length`` and,
for CAMEO, ``curiosity_error``; with ``evaluation_episodes`` also ``eval_mean_return``,
``eval_solved`` and ``eval_mean_length`` from fresh episodes.
``sample_stats``: ``acceptance_rate``, ``is_accepted``, ``log_prior``, ``is_nonfinite``,
``env_steps``, ``proposal_mean_return`` (the return of each new theta, the paper's Fig. 1)
and for CAMEO ``bootstrap_ess``, ``used_fallback``, ``curiosity_loss``,
``curiosity_nonfinite``, ``proposal_curiosity_error``, ``curiosity_weight``.
CAMEO's exploration phase (the steps with a curiosity weight w > 0 before it is annealed to 0)
is warmup: its draws are in ArviZ's ``warmup_posterior`` / ``warmup_sample_stats`` groups,
the retained draws (w = 0, the task's own target) in ``posterior`` / ``sample_stats``, so
every diagnostic describes the retained draws; ``attrs["exploration_steps"]`` is its length and
its env steps count in ``attrs["adaptation_env_steps"]``.
``attrs``: model, kernel, hyperparameters (JSON), seed, package versions, whether the
target moved (CAMEO with a learning curiosity network), and what a warmup or a tempering
ladder adaptation adapted, with its final values and env steps.
"""

from __future__ import annotations

import json
import os
import warnings
from importlib import metadata as importlib_metadata

import arviz as az
import numpy as np

from cameo_mcmc.files import atomic_write, jsonable
from cameo_mcmc.kernels.base import core, kept

# The per-point scalars of an info's ``current_aux`` / ``proposal_aux`` kept in the posterior
EPISODE_SCALARS = ("mean_return", "mean_length", "curiosity_error")
# Per-step fields of a kernel's info kept in sample_stats where the kernel has them
KERNEL_STATS = ("current_nonfinite", "bootstrap_ess", "used_fallback", "curiosity_loss",
                "curiosity_nonfinite", "curiosity_trained", "curiosity_reset", "curiosity_weight")

PACKAGES = ("cameo-mcmc", "jax", "jaxlib", "blackjax", "numpyro", "arviz", "gymnasium", "optax", "numpy")


def _np(x) -> np.ndarray:
    return np.asarray(x)


def env_steps(infos) -> np.ndarray:
    """Env steps simulated by each step, ``[chain, draw]``, from any of our kernels' infos
    (0 for a generic pseudo-marginal kernel, which runs no episodes of ours)."""
    return _np(core(infos).env_steps).astype(np.int64)


def package_versions() -> dict[str, str]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _tempering_stats(tempering, hyper: dict, stats: dict, dims: dict, coords: dict) -> None:
    """NRPT's ladder: per-level and per-pair statistics, with their coordinates."""
    betas = [float(b) for b in hyper.get("betas", range(_np(tempering.index).shape[-1]))]
    stats["env_steps"] = env_steps(tempering)
    stats["level_acceptance_rate"] = _np(tempering.level_acceptance_rate)
    stats["level_mean_return"] = _np(tempering.level_mean_return)
    stats["replica_index"] = _np(tempering.index)
    stats["swap_rate"] = _np(tempering.swap_rate)
    stats["swap_accepted"] = _np(tempering.swap_accepted).astype(bool)
    stats["round_trips"] = _np(tempering.round_trips)
    for k in ("level_acceptance_rate", "level_mean_return", "replica_index"):
        dims[k] = ["level"]
    for k in ("swap_rate", "swap_accepted"):
        dims[k] = ["pair"]
    coords["level"] = betas
    coords["pair"] = [f"{i}-{i + 1}" for i in range(len(betas) - 1)]


def _draws(result, info, tempering, hyper):
    """The posterior and sample-stats arrays ``[chain, draw, ...]`` of a run, their dims and coords."""
    theta = _np(result.positions)
    posterior: dict[str, np.ndarray] = {"theta": theta}
    c = core(info)
    stats: dict[str, np.ndarray] = {
        "acceptance_rate": _np(c.acceptance_rate),
        "is_accepted": _np(c.is_accepted).astype(bool),
        "is_nonfinite": _np(c.is_nonfinite).astype(bool),
        "log_prior": kept(c, c.proposal_log_prior, c.current_log_prior),
    }
    cur, prop = getattr(info, "current_aux", ()), getattr(info, "proposal_aux", ())
    episodes = "mean_return" in getattr(cur, "_fields", ())  # our model kernels' estimates
    # the log-estimate of the chain's point: log U_N from episodes, or a generic estimator's
    posterior["log_utility" if episodes else "log_estimate"] = kept(
        c, c.proposal_log_estimate, c.current_log_estimate)
    if episodes:
        stats["env_steps"] = env_steps(info)
    for name in EPISODE_SCALARS:  # what the kernel's episodes report, at the chain's point
        if name in getattr(cur, "_fields", ()):
            posterior[name] = kept(c, getattr(prop, name), getattr(cur, name))
            if name in ("mean_return", "curiosity_error"):
                stats[f"proposal_{name}"] = _np(getattr(prop, name))
    for name in KERNEL_STATS:  # the kernel's own per-step flags and figures
        if name in getattr(info, "_fields", ()):
            value = _np(getattr(info, name))
            stats[name] = value.astype(bool) if value.dtype == np.bool_ else value
    dims = {"theta": ["param"]}
    coords = {}
    if tempering is not None:
        _tempering_stats(tempering, hyper, stats, dims, coords)
    if result.evaluations is not None:
        ev = result.evaluations
        posterior["eval_mean_return"] = _np(ev.mean_return)
        posterior["eval_solved"] = _np(ev.solved).astype(bool)
        posterior["eval_mean_length"] = _np(ev.mean_length)

    return theta, posterior, stats, dims, coords


def _attrs(model, meta, kernel, hyper, seed, C, K, info, explore, groups, idata) -> dict:
    """The groups' attrs: the run's record, whether its target moved, what adaptation spent."""
    if getattr(info, "curiosity_weight", None) is None:  # the paper's Phi: the target moves while it trains
        moving = kernel in ("cameo-paper", "pt-cameo", "cameo") and hyper.get("curiosity") is not None  # "cameo": saved before
    else:  # a novelty weight that never reached 0 in the run
        moving = explore >= K
    attrs = run_attrs(model, meta, kernel, hyper, seed, C, K)
    attrs.update({
        "evaluation_episodes": int(meta.get("evaluation_episodes", 0)),
        "target_moves": int(bool(moving)),
        "freeze_after": -1 if hyper.get("freeze_after") is None else int(hyper["freeze_after"]),
    })
    if "warmup" in meta:  # what warmup adapted and its final values (sampling.warmup)
        attrs["warmup"] = json.dumps(jsonable(meta["warmup"]), sort_keys=True)
        attrs["adaptation_env_steps"] = int(meta.get("adaptation_env_steps", 0))
    if groups:  # the exploration phase: its draws and env steps are not the retained ones
        attrs["exploration_steps"] = int(explore)
        attrs["adaptation_env_steps"] = int(attrs.get("adaptation_env_steps", 0)) + int(
            idata.warmup_sample_stats["env_steps"].values.sum())
    if "tempering_adaptation" in meta:
        attrs["tempering_adaptation"] = json.dumps(jsonable(meta["tempering_adaptation"]), sort_keys=True)
        attrs["adaptation_env_steps"] = int(meta.get("adaptation_env_steps", 0))
    return attrs


def to_inference_data(result, model=None, *, seed: int | None = None, first_draw: int = 0,
                      segment: bool = False) -> az.InferenceData:
    """Convert a ``cameo_mcmc.sample`` result to InferenceData (see the module docstring).

    Parameters
    ----------
    result : SampleResult
        What ``sample`` returned, or one segment of a run (``draws_on_disk``).
    model : Model, optional
        Names the parameters and gives the attrs (``solved_threshold``, policy).
    seed : int, optional
        Recorded in ``attrs["seed"]``.
    first_draw : int
        The index of the result's first draw in its run (a segment's draws keep their run's
        draw coordinates).
    segment : bool
        The result is one segment of a longer run: a segment whose draws are all exploration
        goes to the warmup groups whole (the run's curiosity weight reaches 0 later).

    Returns
    -------
    arviz.InferenceData
    """
    if hasattr(result, "levels") and hasattr(result, "log_evidence"):  # tempered SMC (sampling.smc_driver)
        return smc_inference_data(result, model, seed=seed)
    meta = dict(result.metadata or {})
    info = result.infos
    tempering = info if hasattr(info, "swap_rate") else None  # NRPT: the beta = 1 level's info
    if tempering is not None:
        info = tempering.cold
    kernel, hyper = meta.get("kernel", "custom"), meta.get("hyperparameters", {})
    theta, posterior, stats, dims, coords = _draws(result, info, tempering, hyper)
    C, K = theta.shape[:2]

    coords["param"] = (model.policy.param_names() if model is not None
                       else [f"theta_{j}" for j in range(theta.shape[-1])])
    explore = exploration_steps(info, K)
    all_warmup = segment and explore == K
    if 0 < explore < K:  # the exploration phase is warmup: kept in ArviZ's warmup groups
        posterior, warmup_posterior = _split(posterior, explore)
        stats, warmup_stats = _split(stats, explore)
        groups = dict(warmup_posterior=warmup_posterior, warmup_sample_stats=warmup_stats, save_warmup=True)
    else:
        groups = {}
    with warnings.catch_warnings():  # [chain, draw] by construction: ArviZ's shape guess is moot
        warnings.filterwarnings("ignore", message="More chains", category=UserWarning)
        idata = az.from_dict(posterior=posterior, sample_stats=stats, coords=coords, dims=dims, **groups)
    # ArviZ numbers each group's draws from 0: the warmup's are first_draw + 0..E-1, the retained
    # first_draw + E..K-1
    for group in idata.groups():
        offset = first_draw + (explore if groups and not group.startswith("warmup") else 0)
        setattr(idata, group, idata[group].assign_coords(draw=offset + np.arange(idata[group].sizes["draw"])))
    if all_warmup:  # a segment of the exploration phase: warmup whole
        idata = az.InferenceData(warmup_posterior=idata.posterior, warmup_sample_stats=idata.sample_stats)
        groups = {"all": True}
    attrs = _attrs(model, meta, kernel, hyper, seed, C, K, info, explore, groups, idata)
    for group in ("warmup_posterior", "warmup_sample_stats") if all_warmup else ("posterior", "sample_stats"):
        idata[group].attrs.update(attrs)
    return idata


def smc_inference_data(result, model=None, *, seed: int | None = None) -> az.InferenceData:
    """A tempered SMC run (``sample_smc``) as InferenceData: the populations are the chains,
    their final particles the draws (``posterior``: ``theta``, ``mean_return``, ``log_utility``,
    ``mean_length`` over each particle's stored episodes; ``sample_stats``: each particle's
    accepted share of the last moves as ``acceptance_rate``, ``is_accepted`` (the first copy of
    each distinct particle: the retained policies, as a chain's accepted states),
    ``log_prior``, ``env_steps`` (a population's total spread over its particles)); the group
    ``smc_levels`` holds per population and level ``sampling.smc_driver.LEVEL_FIELDS``; attrs
    the log-evidence of each population and whether it reached the target."""
    import xarray as xr

    from cameo_mcmc.sampling.smc_driver import LEVEL_FIELDS

    meta = dict(result.metadata or {})
    theta = _np(result.positions)
    C, M = theta.shape[:2]
    steps = np.zeros((C, M), np.int64)
    steps[:, 0] = _np(result.env_steps)  # a population's env steps, once (total_env_steps sums them)
    acc = _np(result.particle_acceptance).astype(np.float64)
    posterior = {"theta": theta, "mean_return": _np(result.mean_return), "log_utility": _np(result.log_estimate),
                 "mean_length": _np(result.mean_length)}
    first = np.zeros((C, M), bool)  # a population's distinct particles: its retained policies
    for c in range(C):
        first[c, np.unique(theta[c].reshape(M, -1), axis=0, return_index=True)[1]] = True
    stats = {"acceptance_rate": acc, "is_accepted": first, "is_nonfinite": np.zeros((C, M), bool),
             "log_prior": _np(result.log_prior), "env_steps": steps}
    coords = {"param": (model.policy.param_names() if model is not None
                        else [f"theta_{j}" for j in range(theta.shape[-1])])}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="More chains", category=UserWarning)
        idata = az.from_dict(posterior=posterior, sample_stats=stats, coords=coords, dims={"theta": ["param"]})
    width = np.shape(result.levels["tempering"])[1]
    levels = xr.Dataset({f: (("chain", "level"), np.asarray(result.levels[f])) for f in LEVEL_FIELDS},
                        coords={"chain": np.arange(C), "level": np.arange(width)})
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*smc_levels.*", category=UserWarning)
        idata.add_groups({"smc_levels": levels})
    hyper = meta.get("hyperparameters", {})
    attrs = run_attrs(model, meta, "smc", hyper, seed, C, M)
    attrs.update({
        "num_particles": int(M),
        "evaluation_episodes": 0,
        "target_moves": 0,
        "freeze_after": -1,
        "log_evidence": json.dumps([float(x) for x in _np(result.log_evidence)]),
        "reached_target": json.dumps([bool(x) for x in _np(result.reached_target)]),
    })
    for group in ("posterior", "sample_stats"):
        idata[group].attrs.update(attrs)
    return idata


def run_attrs(model, meta: dict, kernel: str, hyper: dict, seed: int | None, num_chains: int,
              num_draws: int) -> dict:
    """The attrs every run's groups carry: model, kernel, policy, hyperparameters (JSON), seed,
    sizes, wall time, threshold and package versions."""
    return {
        "model": getattr(model, "name", meta.get("model") or "custom"),
        "model_options": json.dumps(jsonable(getattr(model, "options", {})), sort_keys=True),
        "kernel": kernel,
        "policy": str(getattr(getattr(model, "policy", None), "kind", "custom")),
        "policy_description": str(model.policy.describe()) if model is not None else "",
        "hyperparameters": json.dumps(jsonable(hyper), sort_keys=True),
        "seed": -1 if seed is None else int(seed),
        "num_chains": int(num_chains),
        "num_steps": int(num_draws),
        "wall_time_s": float(meta.get("wall_time_s", float("nan"))),
        "solved_threshold": float(getattr(model, "solved_threshold", float("nan"))),
        "package_versions": json.dumps(package_versions(), sort_keys=True),
    }


def exploration_steps(info, num_draws: int) -> int:
    """E: the draws before E were made with a curiosity weight w > 0 (CAMEO's exploration
    phase), every draw from E on with w = 0. 0 without a curiosity weight; ``num_draws`` when
    the weight never reached 0 (the paper's always-on curiosity)."""
    w = getattr(info, "curiosity_weight", None)
    if w is None:
        return 0
    on = np.nonzero(np.any(np.asarray(w) > 0, axis=0))[0]
    return int(on[-1]) + 1 if len(on) else 0


def _split(group: dict, at: int) -> tuple[dict, dict]:
    """(draws from ``at`` on, draws before ``at``) of each ``[chain, draw, ...]`` array."""
    return {k: v[:, at:] for k, v in group.items()}, {k: v[:, :at] for k, v in group.items()}


def save(idata: az.InferenceData, path: str | os.PathLike) -> str:
    """Write NetCDF atomically: a temporary file in the same folder, then a rename."""
    return atomic_write(path, idata.to_netcdf, ".nc")


def load(path: str | os.PathLike) -> az.InferenceData:
    """Read a run's NetCDF; a clear ``ValueError`` when it is missing or not ours."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"no samples file at {path}")
    try:
        idata = az.from_netcdf(path)
    except Exception as e:  # noqa: BLE001 - corrupt or foreign file
        raise ValueError(f"{path} is not a readable NetCDF samples file ({type(e).__name__})") from None
    if "posterior" not in idata.groups() or "theta" not in idata.posterior:
        raise ValueError(f"{path} holds no cameo-mcmc posterior (no theta)")
    return idata
