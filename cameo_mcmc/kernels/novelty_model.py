"""CAMEO with a shared novelty on a model (``kernels.novelty_cameo`` is the kernel): which CAMEO a
model's hyperparameters mean, the configuration from the model's defaults, and the builder the
spec table names (``cameo-novelty``)."""

from __future__ import annotations

from typing import Any

from ..episodes import engines
from ..episodes import novelty as nv
from ..episodes.estimators import UTILITIES
from .base import ModelAlgorithm, prior_name
from .cameo import PAPER_OWN
from .hyperparameters import (CURIOSITY, CURIOSITY_OPTIONS, ENGINE, REFRESH, SHARED, UTILITY, check_known, choice,
                              flag, resolve)
from .novelty_cameo import NoveltyCAMEOConfig, as_top_level_api, end_exploration
from .priors import as_log_prior
from .pseudo_marginal import check_sigma
from .schedule import CuriositySchedule

__all__ = ["NOVELTY_HYPERPARAMETERS", "PAPER_ONLY", "configure", "end_exploration", "novelty_cameo", "uses_novelty"]


NOVELTY_OWN = ("explore_steps", "anneal_steps", "shared", "novelty_seed")  # the exploration phase's
NOVELTY_HYPERPARAMETERS = SHARED + UTILITY + CURIOSITY + CURIOSITY_OPTIONS + NOVELTY_OWN + REFRESH + ENGINE


# Hyperparameters only the paper's per-chain Phi kernel (``kernels.cameo``) has.
PAPER_ONLY = PAPER_OWN


def is_estimator(value: Any) -> bool:
    return isinstance(value, (nv.Counts, nv.RND, nv.Forward)) or (isinstance(value, str) and value in nv.KINDS)


def uses_novelty(model, hyper: dict) -> bool:
    """Which CAMEO ``cameo(model, **hyper)`` builds.

    Parameters
    ----------
    model : Model
        Its ``defaults["novelty"]`` (the grids' default preset) marks a novelty model.
    hyper : dict
        The hyperparameters given.

    Returns
    -------
    bool
        True (this kernel) when ``curiosity`` names a novelty estimator, or when it is not
        given, none of ``PAPER_ONLY`` is and the model has novelty defaults; False (the
        paper's) otherwise.
    """
    if hyper.get("curiosity") is not None or "curiosity" in hyper:
        return is_estimator(hyper["curiosity"])
    return "novelty" in model.defaults and not any(hyper.get(k) is not None for k in PAPER_ONLY)


def configure(model, **hyper: Any) -> tuple[NoveltyCAMEOConfig, Any, dict]:
    """The configuration on ``model``: ``hyper`` over the model's defaults, validated.

    Parameters
    ----------
    model : Model
        The novelty's own defaults in ``defaults["novelty"]``; sigma, T, N, gamma, utility
        and the prior shared with every kernel.
    **hyper
        ``novelty_cameo``'s hyperparameters; another is a one-line error naming its owner.

    Returns
    -------
    tuple
        ``(config, prior, record)``: the ``NoveltyCAMEOConfig``, the prior and the
        hyperparameters as used (``explore_steps_given`` says whether the schedule is the
        model's, which ``sampling.phases`` fits to a run's length).
    """
    check_known(hyper, NOVELTY_HYPERPARAMETERS, "cameo-novelty")
    if hyper.get("curiosity") is not None and not is_estimator(hyper["curiosity"]):
        raise ValueError(f"cameo-novelty's curiosity is a novelty estimator ({', '.join(nv.KINDS)} or one of "
                         f"episodes.novelty), got {hyper['curiosity']!r}: a Curiosity or its options are the paper's "
                         f"per-chain Phi (cameo-paper)")
    own = model.defaults.get("novelty", {})  # the novelty kernel's defaults (the grids' default preset)
    h = resolve(model.defaults, {k: hyper.get(k) for k in SHARED}, SHARED, "cameo-novelty")
    get = lambda k, default: hyper[k] if hyper.get(k) is not None else own.get(k, default)  # noqa: E731
    h["utility"] = choice("utility", hyper.get("utility") or model.defaults.get("utility", "mean-exp"), UTILITIES)
    h["curiosity"] = hyper["curiosity"] if is_estimator(hyper.get("curiosity")) else own.get("curiosity", "counts")
    h["curiosity_options"] = dict(get("curiosity_options", {}) or {})
    estimator = nv.make(h["curiosity"], model.env, **h["curiosity_options"])
    h["curiosity_weight"] = get("curiosity_weight", 1.0)
    explore = hyper["explore_steps"] if "explore_steps" in hyper else own.get("explore_steps")  # None: always on
    h["explore_steps"], h["anneal_steps"] = explore, get("anneal_steps", 0)
    schedule = CuriositySchedule(h["curiosity_weight"], explore, h["anneal_steps"])
    h["shared"] = flag("shared", get("shared", True))
    h["refresh_current"] = flag("refresh_current", get("refresh_current", False))
    seed = get("novelty_seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"novelty_seed must be an integer >= 0, got {seed!r}")
    h["novelty_seed"] = seed
    h["engine"] = engines.resolve(hyper.get("engine") or "auto", model.env, "cameo-novelty's novelty (its visits)")
    prior = h.pop("prior", None) or model.prior
    config = NoveltyCAMEOConfig(model.env, model.policy, check_sigma(h["sigma"]), h["temperature"],
                                h["num_episodes"], h["gamma"], h["utility"], estimator, schedule, h["shared"],
                                h["refresh_current"], seed)
    # whether the schedule is the model's (``sampling.phases`` fits the model's to a run's length)
    record = {**h, "curiosity": estimator.name, "prior": prior_name(prior), "explore_steps_given": "explore_steps" in hyper}
    return config, prior, record


def novelty_cameo(model, **hyper: Any) -> ModelAlgorithm:
    """CAMEO with a novelty estimator (module docstring) as a ``PopulationAlgorithm``:
    ``step(keys[chain], states[chain], axis_name=None)``.

    Hyperparameters (defaults from ``model.defaults``): ``curiosity`` (``"counts"``, ``"rnd"``,
    ``"forward"`` or an estimator of ``episodes.novelty``) with ``curiosity_options``;
    ``curiosity_weight`` w; ``explore_steps`` (None: always on, the paper's moving target) and
    ``anneal_steps`` (0: a step down, else a linear ramp ending at ``explore_steps``);
    ``shared`` (one estimator for all chains, default, or one per chain); ``refresh_current``
    (default False: exact once w = 0); ``novelty_seed``; ``sigma``, ``temperature``,
    ``num_episodes``, ``gamma``, ``utility``, ``prior`` as for ``mcwm``.

    Parameters
    ----------
    model : Model
        Its ``defaults`` (and ``defaults["novelty"]``) fill what is not given.
    **hyper
        ``NOVELTY_HYPERPARAMETERS`` (``kernels.specs.SPECS["cameo-novelty"]``), as above.

    Returns
    -------
    ModelAlgorithm
        A population kernel (one estimator shared by the chains): ``step(keys[chain],
        states[chain], axis_name=None)``; exact from ``explore_steps`` on.
    """
    config, prior, record = configure(model, **hyper)
    return ModelAlgorithm(as_top_level_api(config, as_log_prior(prior)), model, "cameo-novelty", record)
