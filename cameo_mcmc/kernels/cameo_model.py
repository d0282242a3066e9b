"""The paper's CAMEO on a model (``kernels.cameo`` is the kernel): its hyperparameters checked,
the configuration from the model's defaults, and the builder the spec table names
(``cameo-paper``)."""

from __future__ import annotations

from typing import Any

from ..episodes import curiosity as curiosity_net
from ..episodes import engines
from . import hyperparameters as hp
from .base import ModelAlgorithm, prior_name
from .cameo import CAMEO_HYPERPARAMETERS, EVALUATIONS, CAMEOConfig, as_top_level_api
from .hyperparameters import check_sigma, resolve
from .priors import as_log_prior

__all__ = ["configure", "paper_cameo"]


def _curiosity_config(value: Any) -> curiosity_net.Curiosity | None:
    if value is None or value is False:
        return None
    if value is True:
        return curiosity_net.Curiosity()
    if isinstance(value, curiosity_net.Curiosity):
        return value
    if isinstance(value, dict):
        try:
            return curiosity_net.Curiosity(**value)
        except TypeError as e:
            raise ValueError(f"bad curiosity option: {e}") from None
    raise ValueError(f"curiosity must be one of ('counts', 'rnd', 'forward') (a novelty estimator), a Curiosity "
                     f"(the paper's per-chain Phi), a dict of its options, True or None, got {value!r}")


def _check(h: dict) -> float:
    """The paper's own hyperparameters checked (in place: mu); lambda returned."""
    h["mu"] = hp.unit_interval("mu", h["mu"])
    h.setdefault("curiosity_weight", None)
    if h["curiosity_weight"] is None:
        weight = 1.0 - h["mu"]
    else:
        weight = hp.number("curiosity_weight", h["curiosity_weight"])
        if not (weight >= 0 and weight < float("inf")):
            raise ValueError(f"curiosity_weight must be a finite number >= 0 or None, got {h['curiosity_weight']!r}")
    if h["evaluation"] not in EVALUATIONS:
        raise ValueError(f"evaluation must be one of {EVALUATIONS}, got {h['evaluation']!r}")
    if h["evaluation"] != "rollout" and not h["refresh_current"]:
        raise ValueError(
            "refresh_current=False needs evaluation='rollout': bootstrap and td score the "
            "proposal on the current point's fresh episodes every step")
    if h.get("freeze_after") is not None:
        fa = h["freeze_after"]
        if isinstance(fa, bool) or not isinstance(fa, int) or fa < 0:
            raise ValueError(f"freeze_after must be an integer >= 0 or None, got {fa!r}")
    if not 0.0 < hp.number("ess_threshold", h["ess_threshold"]) <= 1.0:
        raise ValueError(f"ess_threshold must be in (0, 1], got {h['ess_threshold']!r}")
    return weight


def configure(model, **hyper: Any) -> tuple[CAMEOConfig, Any, dict]:
    """CAMEO's configuration on ``model``: the model's defaults overridden by ``hyper``, validated.

    Parameters
    ----------
    model : Model
        Its ``defaults`` fill what is not given.
    **hyper
        ``paper_cameo``'s hyperparameters; an unknown or invalid one is a one-line error.

    Returns
    -------
    tuple
        ``(config, prior, record)``: the ``CAMEOConfig``, the prior (a name or a
        ``logprior_fn``) and the hyperparameters as used (what ``run.json`` records).
    """
    def default(name: str, value: Any) -> None:  # None means the default, as for every kernel
        if hyper.get(name) is None:
            hyper[name] = value

    default("evaluation", "rollout")
    # The model's default applies to "rollout"; bootstrap and td always refresh the current point.
    default("refresh_current", model.defaults.get("refresh_current", True) if hyper["evaluation"] == "rollout" else True)
    hyper.setdefault("curiosity", model.defaults.get("curiosity", curiosity_net.Curiosity()))  # None: no Phi
    default("ess_threshold", 0.5)
    default("self_normalised", True)
    curiosity_given = hyper["curiosity"]
    hyper["curiosity"] = _curiosity_config(curiosity_given)
    h = resolve(model.defaults, {k: v for k, v in hyper.items() if k != "curiosity"},
                tuple(k for k in CAMEO_HYPERPARAMETERS if k != "curiosity"), "cameo-paper")
    h["curiosity"] = hyper["curiosity"]
    weight = _check(h)
    h["engine"] = engines.resolve(h.get("engine", "auto"), model.env, "cameo-paper (Phi, the bootstrap)")
    if weight == 0.0:  # L cannot change the target: no Phi is built, trained or evaluated
        h["curiosity"] = None
    prior = h.pop("prior", None) or model.prior
    as_log_prior(prior)  # validated here, not inside a trace
    config = CAMEOConfig(
        env=model.env, policy=model.policy, sigma=check_sigma(h["sigma"]),
        temperature=h["temperature"], num_episodes=h["num_episodes"], gamma=h["gamma"],
        mu=h["mu"], curiosity_weight=weight, refresh_current=bool(h["refresh_current"]), evaluation=h["evaluation"],
        curiosity=h["curiosity"], freeze_after=h.get("freeze_after"),
        ess_threshold=float(h["ess_threshold"]), self_normalised=bool(h["self_normalised"]),
    )
    record = {**h, "prior": prior_name(prior),
              "curiosity": None if h["curiosity"] is None else dict(h["curiosity"].__dict__)}
    return config, prior, record


def paper_cameo(model, **hyper: Any) -> ModelAlgorithm:
    """The paper's CAMEO (Algorithm 2, ``cameo-paper``) as a ``SamplingAlgorithm`` over flat
    theta, one Phi per chain inside R (``cm.cameo`` builds it, or the shared-novelty CAMEO,
    by the model: ``kernels.specs``).

    Parameters
    ----------
    model : Model
        Its ``defaults`` fill what is not given.
    **hyper
        ``sigma`` (sigma_p), ``mu`` in [0, 1], ``temperature`` T > 0, ``num_episodes`` N,
        ``gamma``; ``curiosity`` (a ``Curiosity``, a dict of its options, or None for no
        curiosity network); ``curiosity_weight`` lambda in R = mu G + lambda L (None: 1 - mu,
        the paper's Eq. 5); ``evaluation`` in ``("rollout", "bootstrap", "td")``;
        ``refresh_current`` (default: the model's, else True, the paper; bootstrap/td always
        refresh; only ``"rollout"`` can keep stored episodes); ``freeze_after`` (None: Phi
        always learns); ``ess_threshold`` (fraction of N below which bootstrap/td fall back to
        fresh episodes, default 0.5); ``self_normalised`` IS weights (default True);
        ``prior`` (default: the model's). ``models.get(name, preset="paper")`` gives the
        paper's mu = 0.5 mixing on the box prior.

    Returns
    -------
    ModelAlgorithm
        A per-chain kernel; its target moves while Phi learns.
    """
    config, prior, record = configure(model, **hyper)
    return ModelAlgorithm(as_top_level_api(config, as_log_prior(prior)), model, "cameo-paper", record)
