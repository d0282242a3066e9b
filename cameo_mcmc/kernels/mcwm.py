"""Monte-Carlo-within-Metropolis over policy parameters: the paper's Algorithm 1.

Each step proposes theta' ~ N(theta_{k-1}, sigma_p^2 I), runs N fresh episodes for theta'
and (``refresh_current=True``, the paper) N fresh episodes for theta_{k-1}, and accepts with
probability min(1, p(theta') U_N(theta') / (p(theta_{k-1}) U_N(theta_{k-1}))), where
log U_N = logsumexp_i(G_i / T) - log N. ``refresh_current=False`` keeps the current point's
estimate: the exact pseudo-marginal chain on f(theta) ∝ p(theta) E[exp(G / T)].
"""

from __future__ import annotations

from typing import Any


from ..episodes.estimators import UTILITIES, UtilityEstimator
from ..episodes import engines
from .base import ModelAlgorithm, prior_name
from .hyperparameters import COMMON_RESETS, CORRELATION, ENGINE, REFRESH, SHARED, UTILITY, choice, common_resets, resolve
from .priors import as_log_prior
from .pseudo_marginal import as_top_level_api as pseudo_marginal

__all__ = ["MCWM_HYPERPARAMETERS", "mcwm"]

MCWM_HYPERPARAMETERS = SHARED + REFRESH + CORRELATION + UTILITY + COMMON_RESETS + ENGINE


def mcwm(model, **hyper: Any) -> ModelAlgorithm:
    """Algorithm 1 as a ``SamplingAlgorithm`` over flat theta (2N episodes per step).

    Hyperparameters (defaults from ``model.defaults``): ``sigma``, ``temperature``,
    ``num_episodes``, ``gamma``, ``refresh_current`` (default True, the paper's MCwM;
    False gives the exact pseudo-marginal chain with N episodes per step) and ``prior``
    (default: the model's). ``correlation`` (rho in [0, 1), exact kernel only) gives the
    correlated pseudo-marginal chain: the episodes' action uniforms are an N(0, I) auxiliary
    variable moved by Crank-Nicolson with correlation rho (``pseudo_marginal``,
    ``UtilityEstimator.correlated``), so theta and theta' are scored with common random numbers.
    ``common_resets`` (with ``correlation``): the episodes' resets are driven by the noise too,
    so on cartpole and acrobot the estimate is a function of theta and the noise alone.
    ``utility``: ``"mean-exp"`` (the paper's U_N, default) or ``"exp-mean"`` (exp of the mean
    return over T: another target, ``episodes.estimators``). ``engine`` (``episodes.engines``:
    ``"auto"``, the default, ``"lockstep"``, ``"pool"`` or ``"pool:S"``) runs the episodes in
    lock-step or in a slot pool shared by all chains: the same episodes, the same target and
    estimator, only the cost changes.

    Parameters
    ----------
    model : Model
        Its ``defaults`` fill what is not given.
    **hyper
        ``MCWM_HYPERPARAMETERS`` (``kernels.specs.SPECS["mcwm"]`` and ``["pm"]``), as above.

    Returns
    -------
    ModelAlgorithm
        A per-chain kernel (``kernel_name`` "mcwm", or "pm" with ``refresh_current=False``).
    """
    hyper.setdefault("refresh_current", True)
    h = resolve(model.defaults, hyper, MCWM_HYPERPARAMETERS, "mcwm")
    prior = h.pop("prior", None) or model.prior
    log_prior = as_log_prior(prior)
    h["utility"] = choice("utility", h.get("utility", "mean-exp"), UTILITIES)
    if h.get("correlation") is not None and h["refresh_current"] and hyper.get("correlation") is None:
        h.pop("correlation")  # a model's default correlation is its exact kernel's: MCwM has no stored noise
        if hyper.get("common_resets") is None:
            h.pop("common_resets", None)
    rho = h.get("correlation")
    h["common_resets"] = common_resets(h.get("common_resets", False), rho)
    h["engine"] = engines.resolve(h.get("engine", "auto"), model.env)
    estimator = UtilityEstimator(model.env, model.policy, h["num_episodes"], h["temperature"], h["gamma"],
                                 h["utility"], h["common_resets"], h["engine"])
    if rho is not None and h["refresh_current"]:
        raise ValueError("correlation is for the exact kernel (pm, refresh_current=False), not MCwM")
    algorithm = pseudo_marginal(
        estimator if rho is None else estimator.correlated, h["sigma"],
        refresh_current=bool(h["refresh_current"]), logprior_fn=log_prior, has_aux=True,
        correlation=rho, noise_shape=None if rho is None else estimator.noise_shape,
    )
    name = "mcwm" if h["refresh_current"] else "pm"
    return ModelAlgorithm(algorithm, model, name, {**h, "prior": prior_name(prior)})
