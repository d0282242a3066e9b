"""Monte-Carlo-within-Metropolis over policy parameters: the paper's Algorithm 1.

Each step proposes theta' ~ N(theta_{k-1}, sigma_p^2 I), runs N fresh episodes for theta'
and (``refresh_current=True``, the paper) N fresh episodes for theta_{k-1}, and accepts with
probability min(1, p(theta') U_N(theta') / (p(theta_{k-1}) U_N(theta_{k-1}))), where
log U_N = logsumexp_i(G_i / T) - log N. ``refresh_current=False`` keeps the current point's
estimate: the exact pseudo-marginal chain on f(theta) ∝ p(theta) E[exp(G / T)].
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp

from ..episodes.estimators import UTILITIES, UtilityEstimator
from ..episodes.pool import check_num_slots
from .base import ModelAlgorithm, prior_name
from .hyperparameters import choice, common_resets, resolve
from .priors import as_log_prior
from .pseudo_marginal import as_top_level_api as pseudo_marginal
from .pseudo_marginal import check_sigma, conclude, propose

__all__ = ["MCWM_HYPERPARAMETERS", "SplitStep", "mcwm", "split_step"]

MCWM_HYPERPARAMETERS = ("sigma", "temperature", "num_episodes", "gamma", "refresh_current", "prior",
                        "correlation", "utility", "common_resets", "num_slots")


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
    return over T: another target, ``episodes.estimators``). ``num_slots`` (an integer) runs
    the episodes in a slot pool of that many slots shared by all chains (``episodes.pool``):
    the same episodes, the same target and estimator, only the engine changes (default None:
    the lock-step ``rollout``).

    Parameters
    ----------
    model : Model
        Its ``defaults`` fill what is not given.
    **hyper
        ``MCWM_HYPERPARAMETERS`` (``kernels.specs.SPECS["mcwm"]`` and ``["pm"]``), as above.

    Returns
    -------
    ModelAlgorithm
        A per-chain kernel (``kernel_name`` "mcwm", or "pm" with ``refresh_current=False``);
        its ``split_step`` is the step in parts, for ``sample_async``.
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
    if h.get("num_slots") is not None:
        h["num_slots"] = check_num_slots(h["num_slots"])
    estimator = UtilityEstimator(model.env, model.policy, h["num_episodes"], h["temperature"], h["gamma"],
                                 h["utility"], h["common_resets"], h.get("num_slots"))
    if rho is not None and h["refresh_current"]:
        raise ValueError("correlation is for the exact kernel (pm, refresh_current=False), not MCwM")
    algorithm = pseudo_marginal(
        estimator if rho is None else estimator.correlated, h["sigma"],
        refresh_current=bool(h["refresh_current"]), logprior_fn=log_prior, has_aux=True,
        correlation=rho, noise_shape=None if rho is None else estimator.noise_shape,
    )
    name = "mcwm" if h["refresh_current"] else "pm"
    split = split_step(estimator, check_sigma(h["sigma"]), rho, bool(h["refresh_current"]), log_prior)
    return ModelAlgorithm(algorithm, model, name, {**h, "prior": prior_name(prior)}).replace(split_step=split)


class SplitStep(NamedTuple):
    """A per-chain step of episodes as three parts, for an engine that runs the episodes of many
    chains' steps itself (``sampling.asynchronous``). Composed with ``rollout`` they are the
    kernel's step.

    Attributes
    ----------
    propose : callable
        ``propose(rng_key, state) -> Move``.
    evaluations : callable
        ``evaluations(state, move) -> (thetas [P, D], keys [P], action_uniforms,
        reset_uniforms)``: the P estimates' policies and rollout keys, and the correlated
        kernel's uniforms of the proposal or None.
    conclude : callable
        ``conclude(state, move, episodes) -> (state, info)`` from the P evaluations' finished
        ``EpisodeResults [P, N, ...]``.
    estimator : UtilityEstimator
    num_evaluations : int
        P: 1 exact, 2 MCwM.
    """

    propose: Callable
    evaluations: Callable
    conclude: Callable
    estimator: UtilityEstimator
    num_evaluations: int


def split_step(estimator: UtilityEstimator, sigma, correlation: float | None, refresh_current: bool,
               log_prior: Callable | None) -> SplitStep:
    """The (exact, correlated or MCwM) pseudo-marginal step on ``estimator``, in parts.

    Parameters
    ----------
    estimator : UtilityEstimator
        The episodes' estimator of log U_N.
    sigma : float or Array
        sigma_p of the random-walk proposal.
    correlation : float or None
        rho of the correlated kernel, or None.
    refresh_current : bool
        MCwM (fresh current estimates, P = 2 evaluations) or exact (P = 1).
    log_prior : callable or None
        ``log_prior(theta)``.

    Returns
    -------
    SplitStep
    """
    P = 2 if refresh_current else 1

    def propose_fn(rng_key, state):
        return propose(rng_key, state, sigma, correlation)

    def evaluations(state, move):
        if refresh_current:
            return (jnp.stack([move.position, state.position]), jnp.stack([move.key_estimate, move.key_refresh]),
                    None, None)
        uniforms = (None, None) if correlation is None else estimator.uniforms(move.noise)
        return move.position[None], move.key_estimate[None], *uniforms

    def conclude_fn(state, move, episodes):
        estimates = ()
        for i in range(P):
            estimates += estimator.from_episodes(jax.tree.map(lambda x, i=i: x[i], episodes))
        return conclude(state, move, estimates, log_prior)

    return SplitStep(propose_fn, evaluations, conclude_fn, estimator, P)
