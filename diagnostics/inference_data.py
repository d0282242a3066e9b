"""Sampler output -> ``arviz.InferenceData`` (DESIGN section 6), and NetCDF files.

``posterior``: ``theta[chain, draw, param]`` (param named after the MLP's weights) and the
per-draw scalars of the chain's current point after each step: ``mean_return``,
``log_utility`` (the log-estimate the MH test used for that point), ``mean_length`` and,
for CAMEO, ``curiosity_error``; with ``evaluation_episodes`` also ``eval_mean_return``,
``eval_solved`` and ``eval_mean_length`` from fresh episodes.
``sample_stats``: ``acceptance_rate``, ``is_accepted``, ``log_prior``, ``is_nonfinite``,
``env_steps``, ``proposal_mean_return`` (the return of each new theta, the paper's Fig. 1)
and for CAMEO ``bootstrap_ess``, ``used_fallback``, ``curiosity_loss``,
``curiosity_nonfinite``, ``proposal_curiosity_error``.
``attrs``: model, kernel, hyperparameters (JSON), seed, package versions, and whether the
target moved (CAMEO with a learning curiosity network).
"""

from __future__ import annotations

import json
import os
from importlib import metadata as importlib_metadata
from typing import Any

import arviz as az
import numpy as np

from cameo_mcmc.files import atomic_write

PACKAGES = ("cameo-mcmc", "jax", "jaxlib", "blackjax", "numpyro", "arviz", "gymnasium", "optax", "numpy")


def _np(x) -> np.ndarray:
    return np.asarray(x)


def _where(accepted, new, old):
    return np.where(_np(accepted), _np(new), _np(old))


def env_steps(infos) -> np.ndarray:
    """Env steps simulated by each step, ``[chain, draw]``, from any of our kernels' infos
    (0 for a generic pseudo-marginal kernel, which runs no episodes of ours)."""
    if hasattr(infos, "env_steps"):  # cameo
        return _np(infos.env_steps).astype(np.int64)
    if hasattr(infos, "current_aux") and hasattr(infos.current_aux, "env_steps"):  # mcwm / pm
        refreshed = _np(infos.num_estimates) == 2
        return (_np(infos.proposal_aux.env_steps) + _np(infos.current_aux.env_steps) * refreshed).astype(np.int64)
    return np.zeros(_np(infos.is_accepted).shape, np.int64)


def package_versions() -> dict[str, str]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _jsonable(obj: Any):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.ndarray, np.generic)) or hasattr(obj, "__array__"):
        arr = np.asarray(obj)
        return arr.item() if arr.ndim == 0 else arr.tolist()
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return repr(obj)


def to_inference_data(result, model=None, *, seed: int | None = None) -> az.InferenceData:
    """Convert a ``cameo_mcmc.sample`` result to InferenceData (see the module docstring)."""
    meta = dict(result.metadata or {})
    info = result.infos
    tempering = info if hasattr(info, "swap_rate") else None  # NRPT: the beta = 1 level's info
    if tempering is not None:
        info = tempering.cold
    theta = _np(result.positions)
    C, K = theta.shape[:2]
    posterior: dict[str, np.ndarray] = {"theta": theta}
    stats: dict[str, np.ndarray] = {
        "acceptance_rate": _np(info.acceptance_rate),
        "is_accepted": _np(info.is_accepted).astype(bool),
        "is_nonfinite": _np(info.is_nonfinite).astype(bool),
    }
    acc = stats["is_accepted"]
    kernel = meta.get("kernel", "custom")
    if hasattr(info, "current_aux") and hasattr(info.current_aux, "mean_return"):  # mcwm / pm
        cur, prop = info.current_aux, info.proposal_aux
        posterior["mean_return"] = _where(acc, prop.mean_return, cur.mean_return)
        posterior["log_utility"] = _where(acc, info.proposal_log_estimate, info.current_log_estimate)
        posterior["mean_length"] = _where(acc, prop.mean_length, cur.mean_length)
        stats["proposal_mean_return"] = _np(prop.mean_return)
        stats["current_nonfinite"] = _np(info.current_nonfinite).astype(bool)
        stats["log_prior"] = _where(acc, info.proposal_log_prior, info.current_log_prior)
        stats["env_steps"] = env_steps(info)
    elif hasattr(info, "current_curiosity_error"):  # cameo
        posterior["mean_return"] = _where(acc, info.proposal_mean_return, info.current_mean_return)
        posterior["log_utility"] = _where(acc, info.proposal_log_utility, info.current_log_utility)
        posterior["mean_length"] = _where(acc, info.proposal_mean_length, info.current_mean_length)
        posterior["curiosity_error"] = _where(acc, info.proposal_curiosity_error, info.current_curiosity_error)
        stats["proposal_mean_return"] = _np(info.proposal_mean_return)
        stats["proposal_curiosity_error"] = _np(info.proposal_curiosity_error)
        stats["log_prior"] = _where(acc, info.proposal_log_prior, info.log_prior)
        stats["env_steps"] = env_steps(info)
        stats["bootstrap_ess"] = _np(info.bootstrap_ess)
        stats["used_fallback"] = _np(info.used_fallback).astype(bool)
        stats["curiosity_loss"] = _np(info.curiosity_loss)
        stats["curiosity_nonfinite"] = _np(info.curiosity_nonfinite).astype(bool)
        stats["curiosity_trained"] = _np(info.curiosity_trained).astype(bool)
        stats["curiosity_reset"] = _np(info.curiosity_reset).astype(bool)
    else:  # a generic pseudo-marginal kernel
        posterior["log_estimate"] = _where(acc, info.proposal_log_estimate, info.current_log_estimate)
        stats["log_prior"] = _where(acc, info.proposal_log_prior, info.current_log_prior)
    dims = {"theta": ["param"]}
    coords = {}
    hyper = meta.get("hyperparameters", {})
    if tempering is not None:
        betas = [float(b) for b in hyper.get("betas", range(_np(tempering.index).shape[-1]))]
        stats["env_steps"] = _np(tempering.env_steps).astype(np.int64)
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
    if result.evaluations is not None:
        ev = result.evaluations
        posterior["eval_mean_return"] = _np(ev.mean_return)
        posterior["eval_solved"] = _np(ev.solved).astype(bool)
        posterior["eval_mean_length"] = _np(ev.mean_length)

    coords["param"] = (model.policy.param_names() if model is not None
                       else [f"theta_{j}" for j in range(theta.shape[-1])])
    idata = az.from_dict(posterior=posterior, sample_stats=stats, coords=coords, dims=dims)
    moving = kernel in ("cameo", "pt-cameo") and hyper.get("curiosity") is not None
    attrs = {
        "model": getattr(model, "name", meta.get("model") or "custom"),
        "model_options": json.dumps(_jsonable(getattr(model, "options", {})), sort_keys=True),
        "kernel": kernel,
        "hyperparameters": json.dumps(_jsonable(hyper), sort_keys=True),
        "seed": -1 if seed is None else int(seed),
        "num_chains": int(C),
        "num_steps": int(K),
        "wall_time_s": float(meta.get("wall_time_s", float("nan"))),
        "evaluation_episodes": int(meta.get("evaluation_episodes", 0)),
        "target_moves": int(bool(moving)),
        "freeze_after": -1 if hyper.get("freeze_after") is None else int(hyper["freeze_after"]),
        "solved_threshold": float(getattr(model, "solved_threshold", float("nan"))),
        "package_versions": json.dumps(package_versions(), sort_keys=True),
    }
    if "tempering_adaptation" in meta:
        attrs["tempering_adaptation"] = json.dumps(_jsonable(meta["tempering_adaptation"]), sort_keys=True)
        attrs["adaptation_env_steps"] = int(meta.get("adaptation_env_steps", 0))
    for group in ("posterior", "sample_stats"):
        idata[group].attrs.update(attrs)
    return idata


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
