"""Differential-evolution population moves for pseudo-marginal chains (ter Braak 2006).

The chains are one population, updated in two halves in turn: at every step the even chains
move first, each proposing

    theta' = theta + s (theta_a - theta_b) + eps,   eps ~ N(0, jitter^2 I),

with a != b drawn uniformly from the odd chains' current positions (held fixed while the even
chains move), then the odd chains move the same way with differences of the even chains' new
positions. Given the other half, the difference theta_a - theta_b is symmetric about 0 (a and b
are exchangeable), so the proposal is symmetric and each half-update is a Metropolis-Hastings
kernel for the product of the chains' targets with the other half fixed; their composition
leaves the product invariant (docs/design.md §4). Each chain is an exact pseudo-marginal chain
(``refresh_current=False``): it keeps the estimate it was accepted with, its auxiliary
variable. The scale s is 2.38 / sqrt(2 D) (ter Braak's optimum for a Gaussian target) and, with
probability ``jump_probability``, 1: a jump between modes that the population spans.

What the population learns is the scale and shape of the region the chains occupy, as
CMA-ES's covariance does, without any adaptation: the proposal at step k depends only on the
other chains' current states. The acceptance test is the shared
``pseudo_marginal.accept`` (``acceptance.metropolis_hastings`` and the info record).

The kernel acts on all chains at once (``population = True``): ``sample`` calls
``step(keys[chain], states[chain])``. Sharded over devices, each device moves its own chains
and sees the others' positions through ``all_gather`` over the chain axis; the halves are by
parity, so every device moves half of its chains in each phase.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from ..envs.base import Array
from ..episodes import engines
from ..episodes.estimators import UTILITIES, UtilityEstimator
from ..keys import stream
from .base import ModelAlgorithm, PopulationAlgorithm, check_population_batch, prior_name
from .hyperparameters import (ENGINE, PRIOR, SHARED, TARGET, UTILITY, check_known, choice, number, resolve,
                              unit_interval)
from .priors import as_log_prior
from .pseudo_marginal import PseudoMarginalState, accept, call_estimator
from .pseudo_marginal import init as pm_init

__all__ = ["DE_HYPERPARAMETERS", "as_top_level_api", "build_kernel", "default_scale", "differential_evolution",
           "differential_proposal", "init", "settings"]

DE_OWN = ("de_scale", "jitter", "jump_probability")  # the moves' own (settings)
DE_HYPERPARAMETERS = TARGET + PRIOR + UTILITY + ENGINE + DE_OWN


def default_scale(num_params: int) -> float:
    """ter Braak's differential-evolution scale.

    Parameters
    ----------
    num_params : int
        D, the dimension of theta.

    Returns
    -------
    float
        s = 2.38 / sqrt(2 D).
    """
    return 2.38 / float(np.sqrt(2.0 * num_params))


def differential_proposal(key: Array, theta: Array, others: Array, scale: Array, jitter: Array,
                          jump_probability: Array) -> Array:
    """The DE move: theta + s (z_a - z_b) + eps, symmetric given ``others``.

    Parameters
    ----------
    key : Array
        The move's key.
    theta : Array
        [D], the chain's position.
    others : Array
        [M, D], the other half's positions; a != b drawn from them.
    scale : Array
        s (s = 1 with probability ``jump_probability``: a mode jump).
    jitter : Array
        sd of eps ~ N(0, jitter^2 I).
    jump_probability : Array
        As above.

    Returns
    -------
    Array
        [D], the proposal.
    """
    k_pick, k_jump, k_eps = jax.random.split(key, 3)
    a, b = jax.random.choice(k_pick, others.shape[0], (2,), replace=False)
    s = jnp.where(jax.random.uniform(k_jump) < jump_probability, 1.0, scale)
    return theta + s * (others[a] - others[b]) + jitter * jax.random.normal(k_eps, theta.shape)


def _half_step(keys, states: PseudoMarginalState, others: Array, log_estimate_fn, logprior_fn, has_aux,
               scale, jitter, jump_probability):
    """One MH step of each chain in ``states`` (one half) against the other half's positions."""

    def one(key, state):
        key_proposal, key_accept = jax.random.split(key)
        new_position = differential_proposal(key_proposal, state.position, others, scale, jitter,
                                             jump_probability)
        new_log_est, new_aux = call_estimator(log_estimate_fn, has_aux, stream(key, "estimate"), new_position)
        new_log_prior = jnp.asarray(logprior_fn(new_position) if logprior_fn else 0.0, jnp.float32)
        proposed = PseudoMarginalState(new_position, new_log_est, new_log_prior, new_aux, state.noise)
        kept, info = accept(key_accept, state, proposed)
        return kept, info

    return jax.vmap(one)(keys, states)


def build_kernel(has_aux: bool = False) -> Callable:
    """The population transition: the even chains move against the odd ones, then the odd ones.

    Parameters
    ----------
    has_aux : bool
        The estimator returns ``(log_estimate, aux)``.

    Returns
    -------
    callable
        ``kernel(keys, states, log_estimate_fn, logprior_fn, scale, jitter, jump_probability,
        axis_name=None) -> (PseudoMarginalState, PseudoMarginalInfo)`` over all chains (leading
        axis [chain]); under ``shard_map`` ``axis_name`` is the chain axis, and the states are
        this device's chains.
    """

    def kernel(keys, states, log_estimate_fn, logprior_fn, scale, jitter, jump_probability,
               axis_name: str | None = None):
        local = keys.shape[0]
        if local % 2:
            raise ValueError(f"differential evolution moves the chains in two halves by parity: each "
                             f"device needs an even number of chains, got {local}")
        gather = (lambda x: x) if axis_name is None else (
            lambda x: jax.lax.all_gather(x, axis_name, tiled=True))
        take = lambda tree, sl: jax.tree.map(lambda x: x[sl], tree)  # noqa: E731
        out_infos = [None, None]
        current = states
        for phase in (0, 1):  # even chains move against the odd ones, then the odd against the even
            positions = gather(current.position)  # [chain, D], every device's
            others = positions[1 - phase::2]
            moved, info = _half_step(keys[phase::2], take(current, slice(phase, None, 2)), others,
                                     log_estimate_fn, logprior_fn, has_aux, scale, jitter, jump_probability)
            out_infos[phase] = info
            current = jax.tree.map(lambda full, part, p=phase: full.at[p::2].set(part), current, moved)

        def interleave(even, odd):
            return jnp.stack([even, odd], axis=1).reshape((local,) + even.shape[1:])

        return current, jax.tree.map(interleave, *out_infos)

    return kernel


def init(position: Array, rng_key: Array, log_estimate_fn: Callable, logprior_fn: Callable | None = None,
         has_aux: bool = False):
    """A chain's state: the exact pseudo-marginal chain's (``pseudo_marginal.init``).

    Parameters
    ----------
    position : Array
        [D], the initial point.
    rng_key : Array
        Key of the first estimate.
    log_estimate_fn : callable
        ``(rng_key, x) -> log L_hat(x)`` (or ``(log L_hat, aux)`` with ``has_aux``).
    logprior_fn : callable, optional
        ``x -> log p(x)``; None is flat.
    has_aux : bool
        As above.

    Returns
    -------
    PseudoMarginalState
    """
    return pm_init(position, rng_key, log_estimate_fn, logprior_fn, has_aux)


def settings(num_params: int, de_scale: float | None = None, jitter: float = 1e-3,
             jump_probability: float = 0.1) -> dict:
    """The moves' settings, checked.

    Parameters
    ----------
    num_params : int
        D, for the default scale.
    de_scale : float, optional
        s (None: ``default_scale(D)``), > 0.
    jitter : float
        sd of the move's Gaussian jitter, >= 0.
    jump_probability : float
        In [0, 1]: the chance of s = 1.

    Returns
    -------
    dict
        ``de_scale``, ``jitter``, ``jump_probability``; a bad one is a one-line error.
    """
    scale = default_scale(num_params) if de_scale is None else number("de_scale", de_scale, "a number > 0")
    if not scale > 0:
        raise ValueError(f"de_scale must be > 0, got {de_scale!r}")
    jitter = number("jitter", jitter, "a number >= 0")
    if not (jitter >= 0 and np.isfinite(jitter)):
        raise ValueError(f"jitter must be a finite number >= 0, got {jitter!r}")
    return {"de_scale": scale, "jitter": jitter, "jump_probability": unit_interval("jump_probability",
                                                                                  jump_probability)}


def as_top_level_api(log_estimate_fn: Callable, num_params: int, *, logprior_fn: Callable | None = None,
                     has_aux: bool = False, de_scale: float | None = None, jitter: float = 1e-3,
                     jump_probability: float = 0.1) -> PopulationAlgorithm:
    """Differential-evolution pseudo-marginal MH for any estimator over flat ``x``.

    Parameters
    ----------
    log_estimate_fn : callable
        ``(rng_key, x) -> log L_hat(x)`` (or ``(log L_hat, aux)`` with ``has_aux``).
    num_params : int
        D.
    logprior_fn : callable, optional
        ``x -> log p(x)``; None is flat.
    has_aux : bool
        As above.
    de_scale, jitter, jump_probability
        The moves' settings (``settings``).

    Returns
    -------
    PopulationAlgorithm
        ``init(position, rng_key)`` per chain, ``step(keys[chain], states[chain],
        axis_name=None)`` over an even number of chains.
    """
    if not callable(log_estimate_fn):
        raise ValueError("log_estimate_fn must be callable (rng_key, position) -> log-estimate")
    scale, jitter, jump = settings(num_params, de_scale, jitter, jump_probability).values()
    kernel = build_kernel(has_aux)

    def init_fn(position, rng_key):
        return init(position, rng_key, log_estimate_fn, logprior_fn, has_aux)

    def step_fn(keys, states, axis_name=None):
        check_population_batch(keys, states, "de")
        return kernel(keys, states, log_estimate_fn, logprior_fn, jnp.float32(scale), jnp.float32(jitter),
                      jnp.float32(jump), axis_name)

    return PopulationAlgorithm(init_fn, step_fn)


def differential_evolution(model, **hyper: Any) -> ModelAlgorithm:
    """DE population moves on ``model``: exact pseudo-marginal chains on
    p(theta) E[exp(G / T)] (``num_episodes`` N per estimate, ``temperature`` T, ``gamma``,
    ``prior``: the model's unless given), proposing from the other chains' differences
    (``de_scale``: default 2.38 / sqrt(2 D); ``jitter``; ``jump_probability``); ``utility`` as
    for ``mcwm``. Needs an even
    number of chains, at least 4.

    Parameters
    ----------
    model : Model
        Its ``defaults`` fill what is not given.
    **hyper
        ``DE_HYPERPARAMETERS`` (``kernels.specs.SPECS["de"]``), as above.

    Returns
    -------
    ModelAlgorithm
        A population kernel: ``step(keys[chain], states[chain], axis_name=None)``.
    """
    check_known(hyper, DE_HYPERPARAMETERS, "de")
    own = {k: hyper.pop(k) for k in DE_OWN if k in hyper}
    defaults = {k: model.defaults[k] for k in DE_OWN if k in model.defaults}
    own = {**defaults, **{k: v for k, v in own.items() if v is not None}}
    h = resolve(model.defaults, {**hyper, "sigma": None}, SHARED + UTILITY + ENGINE, "de")
    h.pop("sigma", None)
    h["utility"] = choice("utility", h.get("utility", "mean-exp"), UTILITIES)
    prior = h.pop("prior", None) or model.prior
    h["engine"] = engines.resolve(h.get("engine", "auto"), model.env)
    estimator = UtilityEstimator(model.env, model.policy, h["num_episodes"], h["temperature"], h["gamma"],
                                 h["utility"], engine=h["engine"])
    base = as_top_level_api(estimator, model.policy.num_params, logprior_fn=as_log_prior(prior), has_aux=True,
                            **own)
    init, step = base.init, base.step

    def init_fn(position, rng_key):
        model.policy.check_theta(position)
        return init(position, rng_key)

    record = {**h, **settings(model.policy.num_params, **own), "prior": prior_name(prior)}
    return ModelAlgorithm(PopulationAlgorithm(init_fn, step), model, "de", record)
