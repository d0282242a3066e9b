"""Pseudo-marginal Langevin proposals (Nemeth, Sherlock & Fearnhead 2016), docs/design.md §4.

For a target pi(x) ∝ p(x) L(x) with only noisy estimates, the estimator returns, from one set
of auxiliary variables u, both the log-estimate log L_hat(x, u) and an estimate g_hat(x, u) of
grad log L(x) (``estimate_fn(rng_key, x) -> (log L_hat, g_hat[, aux])``). The state keeps
both, with g(x, u) = grad log p(x) + g_hat(x, u). The proposal is preconditioned MALA,

    x' = x + S (d(x, u) + z),   d(x, u) = trunc(S^T g(x, u) / 2),   z ~ N(0, I),

(S the scale: a number, a vector of per-component scales or a square matrix, as in the random
walk; the drift S S^T g / 2, written in the whitened coordinates of the move), and x' gets
fresh auxiliary variables u'. The move (x, u) -> (x', u') is accepted with

    [p(x') L_hat(x', u') q(x | x', u')] / [p(x) L_hat(x, u) q(x' | x, u)],

where q(. | x', u') uses the gradient estimated from x''s own episodes: since the drift is a
function of (x, u), the chain is MH on the extended target p(x) L_hat(x, u) m(u) and its
x-marginal is pi exactly, whatever the noise of either estimate. ``max_drift`` truncates the
whitened drift to that norm (MALTA, Roberts & Tweedie 1996): still a function of (x, u), still
exact, and a chain whose gradient estimate is huge (returns of hundreds over T) does not
propose from the far side of the space. ``correlation`` moves the estimator's N(0, I) noise by
Crank-Nicolson as in ``pseudo_marginal`` (reversible with respect to N(0, I), so no term in
the ratio). Nothing adapts: S is fixed (``sampling.warmup.adapt_scale`` fits it in a warmup
whose draws are discarded). The test is the shared ``pseudo_marginal.accept`` with the
Hastings term log q(x | x') - log q(x' | x).

On the model (``langevin``), g_hat is the likelihood-ratio gradient of log U_N from the
state's own episodes (``UtilityEstimator.with_gradient``).
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
from blackjax.base import SamplingAlgorithm

from ..envs.base import Array
from ..episodes import engines
from ..episodes.estimators import UTILITIES, UtilityEstimator
from ..keys import as_key, stream
from .base import ModelAlgorithm, prior_name
from .hyperparameters import (COMMON_RESETS, CORRELATION, ENGINE, SHARED, UTILITY, choice, common_resets, number,
                              resolve)
from .priors import as_log_prior
from .pseudo_marginal import PseudoMarginalInfo, accept, check_correlation, check_initial_estimate, check_sigma

__all__ = ["LANGEVIN_HYPERPARAMETERS", "LangevinState", "as_top_level_api", "build_kernel", "check_max_drift",
           "init", "langevin", "whitened_drift"]

LANGEVIN_HYPERPARAMETERS = SHARED + CORRELATION + UTILITY + ("max_drift",) + COMMON_RESETS + ENGINE


class LangevinState(NamedTuple):
    """One pseudo-marginal Langevin chain.

    Attributes
    ----------
    position, log_estimate, log_prior, aux, noise
        As ``PseudoMarginalState``'s.
    grad : Array
        g = grad log p + g_hat at the point, from the episodes its estimate came from (the
        auxiliary variables).
    """

    position: Array
    log_estimate: Array
    log_prior: Array
    aux: Any
    noise: Any
    grad: Array


def _apply(scale: Array, v: Array) -> Array:
    return scale @ v if jnp.ndim(scale) == 2 else scale * v


def _apply_transpose(scale: Array, v: Array) -> Array:
    return scale.T @ v if jnp.ndim(scale) == 2 else scale * v


def _solve(scale: Array, v: Array) -> Array:
    return jnp.linalg.solve(scale, v) if jnp.ndim(scale) == 2 else v / scale


def whitened_drift(scale: Array, grad: Array, max_drift: float | None) -> Array:
    """The whitened drift of the Langevin move.

    Parameters
    ----------
    scale : Array
        S: a scalar, per-component scales or a scale matrix.
    grad : Array
        g at the point.
    max_drift : float or None
        The drift's largest norm (None: no bound).

    Returns
    -------
    Array
        d = S^T g / 2, scaled down to norm ``max_drift`` where it is longer.
    """
    d = 0.5 * _apply_transpose(scale, grad)
    if max_drift is None:
        return d
    norm = jnp.linalg.norm(d)
    return d * jnp.minimum(1.0, max_drift / jnp.maximum(norm, 1e-30))


def _evaluate(estimate_fn, has_aux, logprior_fn, key, position, noise):
    out = estimate_fn(key, position) if noise is None else estimate_fn(key, position, noise)
    if has_aux:
        log_est, grad, aux = out
    else:
        (log_est, grad), aux = out, ()
    if logprior_fn is None:
        log_prior, grad_prior = jnp.float32(0.0), jnp.zeros_like(position)
    else:
        log_prior, grad_prior = jax.value_and_grad(lambda x: jnp.sum(logprior_fn(x)))(position)
    grad = jnp.asarray(grad, jnp.float32).reshape(jnp.shape(position)) + grad_prior
    return jnp.asarray(log_est, jnp.float32).reshape(()), jnp.asarray(log_prior, jnp.float32), grad, aux


def init(position: Array, rng_key: Array, estimate_fn: Callable, logprior_fn: Callable | None = None,
         has_aux: bool = False, noise_shape: tuple[int, ...] | None = None) -> LangevinState:
    """A chain at ``position``: the likelihood and its gradient there (one estimator call).

    Parameters
    ----------
    position : Array
        [D], the initial point.
    rng_key : Array
        Key of the first estimate (and of the noise).
    estimate_fn : callable
        ``(rng_key, x) -> (log L_hat, grad)`` (``as_top_level_api``).
    logprior_fn : callable, optional
        ``x -> log p(x)``; None is flat.
    has_aux : bool
        ``estimate_fn`` returns a third output.
    noise_shape : tuple of int, optional
        The correlated kernel's noise shape.

    Returns
    -------
    LangevinState
    """
    rng_key = as_key(rng_key)
    position = jnp.asarray(position, jnp.float32)
    noise = None if noise_shape is None else jax.random.normal(stream(rng_key, "noise"), noise_shape)
    log_est, log_prior, grad, aux = _evaluate(estimate_fn, has_aux, logprior_fn, rng_key, position, noise)
    check_initial_estimate(log_est, log_prior)
    return LangevinState(position, log_est, log_prior, aux, () if noise is None else noise, grad)


def build_kernel(has_aux: bool = False, correlation: float | None = None,
                 max_drift: float | None = None) -> Callable:
    """The pseudo-marginal MALA transition (the Hastings ratio of the drifted move included).

    Parameters
    ----------
    has_aux : bool
        ``estimate_fn`` returns a third output.
    correlation : float, optional
        rho of the Crank-Nicolson move of the noise.
    max_drift : float, optional
        The whitened drift's largest norm.

    Returns
    -------
    callable
        ``kernel(rng_key, state, estimate_fn, logprior_fn, sigma) -> (LangevinState,
        PseudoMarginalInfo)``.
    """

    def kernel(rng_key: Array, state: LangevinState, estimate_fn: Callable, logprior_fn: Callable | None,
               sigma: Array) -> tuple[LangevinState, PseudoMarginalInfo]:
        rng_key = as_key(rng_key)
        key_proposal, key_accept = jax.random.split(rng_key, 2)
        z = jax.random.normal(key_proposal, jnp.shape(state.position))
        drift = whitened_drift(sigma, state.grad, max_drift)
        new_position = state.position + _apply(sigma, drift + z)
        if correlation is None:
            new_noise = None
        else:  # Crank-Nicolson, reversible w.r.t. N(0, I): no term in the ratio
            eps = jax.random.normal(stream(rng_key, "noise"), jnp.shape(state.noise))
            new_noise = correlation * state.noise + jnp.sqrt(1.0 - correlation**2) * eps
        log_est, log_prior, grad, aux = _evaluate(estimate_fn, has_aux, logprior_fn, stream(rng_key, "estimate"),
                                                  new_position, new_noise)
        # the reverse move's standard normal: x = x' + S (d(x', u') + z_reverse)
        z_reverse = _solve(sigma, state.position - new_position) - whitened_drift(sigma, grad, max_drift)
        log_hastings = 0.5 * (jnp.sum(z**2) - jnp.sum(z_reverse**2))
        proposed = LangevinState(new_position, log_est, log_prior, aux, () if new_noise is None else new_noise, grad)
        return accept(key_accept, state, proposed, log_hastings=log_hastings)

    return kernel


def check_max_drift(max_drift: Any) -> float | None:
    """The drift bound, checked.

    Parameters
    ----------
    max_drift : float or None
        > 0, or None for no bound.

    Returns
    -------
    float or None
    """
    if max_drift is None:
        return None
    v = number("max_drift", max_drift, "a number > 0 (the whitened drift's largest norm) or None")
    if not v > 0:
        raise ValueError(f"max_drift must be > 0 (or None for no bound), got {max_drift!r}")
    return v


def as_top_level_api(estimate_fn: Callable, sigma: Any, *, logprior_fn: Callable | None = None,
                     has_aux: bool = False, correlation: float | None = None,
                     noise_shape: tuple[int, ...] | None = None,
                     max_drift: float | None = None) -> SamplingAlgorithm:
    """Pseudo-marginal MALA as a ``blackjax.base.SamplingAlgorithm`` over flat positions.

    Parameters
    ----------
    estimate_fn : callable
        ``(rng_key, x) -> (log L_hat, grad log L_hat estimate)``, both from the same random
        numbers; ``(rng_key, x, noise)`` with ``correlation``.
    sigma : float, array or matrix
        The scale S (module docstring).
    logprior_fn : callable, optional
        ``x -> log p(x)`` (differentiable); None is flat.
    has_aux : bool
        ``estimate_fn`` returns a third output, kept in the state and info.
    correlation : float, optional
        rho in [0, 1): the correlated kernel.
    noise_shape : tuple of int, optional
        The noise's shape (with ``correlation``).
    max_drift : float, optional
        The whitened drift's largest norm (None: unbounded).

    Returns
    -------
    blackjax.base.SamplingAlgorithm
        ``init(position, rng_key)``, ``step(rng_key, state) -> (LangevinState,
        PseudoMarginalInfo)``.
    """
    if not callable(estimate_fn):
        raise ValueError("estimate_fn must be callable (rng_key, position) -> (log-estimate, gradient)")
    if logprior_fn is not None and not callable(logprior_fn):
        raise ValueError("logprior_fn must be a callable position -> log-prior, or None")
    sigma = check_sigma(sigma)
    correlation, noise_shape = check_correlation(correlation, noise_shape)
    kernel = build_kernel(has_aux, correlation, check_max_drift(max_drift))

    def init_fn(position: Array, rng_key: Array) -> LangevinState:
        return init(position, rng_key, estimate_fn, logprior_fn, has_aux, noise_shape)

    def step_fn(rng_key: Array, state: LangevinState):
        return kernel(rng_key, state, estimate_fn, logprior_fn, sigma)

    return SamplingAlgorithm(init_fn, step_fn)


def langevin(model, **hyper: Any):
    """Pseudo-marginal Langevin on ``model``: the exact chain on p(theta) U(theta) (``utility``
    and its target as for ``pm``) proposing along the likelihood-ratio gradient of log U_N from
    the current point's own episodes (``UtilityEstimator.with_gradient``). Hyperparameters
    (defaults from ``model.defaults``): ``sigma`` (the scale S), ``temperature``,
    ``num_episodes``, ``gamma``, ``prior``, ``utility``, ``correlation`` and ``common_resets``
    (common random numbers, as for ``pm``) and ``max_drift`` (default 1: the drift moves at most one proposal sd).

    Parameters
    ----------
    model : Model
        Its ``defaults`` fill what is not given.
    **hyper
        ``LANGEVIN_HYPERPARAMETERS`` (``kernels.specs.SPECS["langevin"]``), as above.

    Returns
    -------
    ModelAlgorithm
        A per-chain kernel, exact for p(theta) U(theta) (the Hastings term of the drift included).
    """
    h = resolve(model.defaults, hyper, LANGEVIN_HYPERPARAMETERS, "langevin")
    prior = h.pop("prior", None) or model.prior
    h["utility"] = choice("utility", h.get("utility", "mean-exp"), UTILITIES)
    h["max_drift"] = check_max_drift(h.get("max_drift", 1.0))
    h["engine"] = engines.resolve(h.get("engine", "auto"), model.env, "langevin's gradient")
    rho = h.get("correlation")
    h["common_resets"] = common_resets(h.get("common_resets", False), rho)
    estimator = UtilityEstimator(model.env, model.policy, h["num_episodes"], h["temperature"], h["gamma"],
                                 h["utility"], h["common_resets"])
    algorithm = as_top_level_api(
        estimator.with_gradient if rho is None else estimator.correlated_with_gradient, h["sigma"],
        logprior_fn=as_log_prior(prior), has_aux=True, correlation=rho,
        noise_shape=None if rho is None else estimator.noise_shape, max_drift=h["max_drift"])
    init, step = algorithm

    def init_fn(position, rng_key):
        model.policy.check_theta(position)
        return init(position, rng_key)

    return ModelAlgorithm(SamplingAlgorithm(init_fn, step), model, "langevin", {**h, "prior": prior_name(prior)})
