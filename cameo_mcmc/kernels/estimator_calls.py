"""Calling a kernel's noisy estimator (``kernels.pseudo_marginal`` re-exports these): the call with
or without its auxiliary output, the env steps an estimate cost, and the check of the initial
estimate before a chain starts."""

from __future__ import annotations

from typing import Any, Callable

import jax.numpy as jnp
import numpy as np

from ..envs.base import Array, is_concrete

__all__ = ["call_estimator", "check_initial_estimate", "estimate_env_steps"]

ArrayTree = Any


def estimate_env_steps(aux: Any) -> Array:
    """An estimate's cost in env steps.

    Parameters
    ----------
    aux : pytree
        An estimator's auxiliary output.

    Returns
    -------
    Array
        int32 ``aux.env_steps`` (our episode summaries), else 0.
    """
    return jnp.asarray(getattr(aux, "env_steps", 0), jnp.int32)


def call_estimator(log_estimate_fn: Callable, has_aux: bool, key: Array, position: ArrayTree,
                   noise: Any = None) -> tuple[Array, Any]:
    """One estimator call, with or without aux and noise.

    Parameters
    ----------
    log_estimate_fn : callable
        ``(key, position) -> log_est`` or ``(key, position, noise) -> log_est``, with
        ``(log_est, aux)`` returned under ``has_aux``.
    has_aux : bool
        Whether it returns an aux.
    key : Array
        The estimate's key.
    position : pytree
        The point.
    noise : Array, optional
        The correlated kernel's noise (None: not passed).

    Returns
    -------
    tuple
        ``(log_est, aux)``: a float32 scalar and the aux (``()`` without one).
    """
    out = log_estimate_fn(key, position) if noise is None else log_estimate_fn(key, position, noise)
    if has_aux:
        log_est, aux = out
    else:
        log_est, aux = out, ()
    return jnp.asarray(log_est, jnp.float32).reshape(()), aux


def check_initial_estimate(log_estimate: Array, log_prior: Array) -> None:
    """Refuse a start the exact chain could never leave.

    At a concrete init (not inside jit/vmap) a NaN or -inf initial estimate or prior would
    freeze the chain forever (every ratio NaN or rejected).

    Parameters
    ----------
    log_estimate : Array
        The initial log-estimate(s).
    log_prior : Array
        The initial log-prior(s).

    Returns
    -------
    None
        Raises ``ValueError`` naming the fix.
    """
    if is_concrete(log_estimate) and is_concrete(log_prior):
        e, p = np.asarray(log_estimate), np.asarray(log_prior)
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(p))):
            raise ValueError(
                f"the initial position's log-estimate is {e} and log-prior {p}: a chain started "
                f"there never moves; start inside the prior's support where the estimator is finite")
