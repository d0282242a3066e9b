"""Priors over the flat policy parameters theta.

The paper's box prior (Sec. IV-A): log p(theta) = -(1/D) sum_j 1[|theta_j| > 1] (theta_j^2 - 1)^2,
flat on [-1, 1]^D and pulling back what leaves it (a uniform prior on [-1, 1]^D would cancel
in the MH ratio and leave theta free to grow by a scale factor). ``"box:a"`` widens the box
to [-a, a]^D: -(1/D) sum_j 1[|theta_j| > a] (theta_j^2 - a^2)^2 (a = 1 is the paper's);
``"normal:s"`` is N(0, s^2 I) (up to its constant).
Any ``numpyro.distributions.Distribution`` works too, summed over the components of theta.
"""

from __future__ import annotations

import functools
from typing import Any, Callable

import jax.numpy as jnp
from numpyro.distributions import Distribution

from ..envs.base import Array

__all__ = ["PRIOR_NAMES", "as_log_prior", "box_log_prior", "flat_log_prior", "normal_log_prior"]

LogPrior = Callable[[Array], Array]
PRIOR_NAMES = ("box", "box:WIDTH", "normal:SCALE", "flat")


def box_log_prior(theta: Array, width: float = 1.0) -> Array:
    """The paper's box prior (Sec. IV-A) on [-width, width]^D.

    Parameters
    ----------
    theta : Array
        [..., D].
    width : float
        a (1: the paper's).

    Returns
    -------
    Array
        [...]: -(1/D) sum_j 1[|theta_j| > a] (theta_j^2 - a^2)^2.
    """
    excess = jnp.where(jnp.abs(theta) > width, (theta**2 - width**2) ** 2, 0.0)
    return -jnp.mean(excess, axis=-1)


def normal_log_prior(theta: Array, scale: float = 1.0) -> Array:
    """N(0, scale^2 I) up to its normalising constant.

    Parameters
    ----------
    theta : Array
        [..., D].
    scale : float
        s.

    Returns
    -------
    Array
        [...]: -sum_j theta_j^2 / (2 s^2).
    """
    return -0.5 * jnp.sum((theta / scale) ** 2, axis=-1)


def flat_log_prior(theta: Array) -> Array:
    """The improper flat prior (the paper's "uniform" baseline).

    Parameters
    ----------
    theta : Array
        [..., D].

    Returns
    -------
    Array
        [...] zeros.
    """
    return jnp.zeros(jnp.shape(theta)[:-1], jnp.float32)


def _parameter(spec: str, head: str) -> float | None:
    """``"head:v"`` -> v when v is a finite number > 0, else None."""
    if not spec.startswith(head + ":"):
        return None
    try:
        v = float(spec[len(head) + 1:])
    except ValueError:
        return None
    return v if 0 < v < float("inf") else None


def as_log_prior(prior: Any, name: str = "prior") -> LogPrior:
    """A prior as the function ``theta -> log p(theta)`` the kernels call.

    Parameters
    ----------
    prior : str, numpyro Distribution or callable
        ``"box"``, ``"box:WIDTH"``, ``"normal:SCALE"``, ``"flat"``, a distribution (summed over
        the components of theta), or a callable ``theta -> log p``.
    name : str
        The argument an error names.

    Returns
    -------
    callable
        A bad spec is a one-line ``ValueError`` listing ``PRIOR_NAMES``.
    """
    if isinstance(prior, str):
        width, scale = _parameter(prior, "box"), _parameter(prior, "normal")
        if prior == "box" or width == 1.0:
            return box_log_prior
        if width is not None:
            return functools.partial(box_log_prior, width=width)
        if scale is not None:
            return functools.partial(normal_log_prior, scale=scale)
        if prior == "flat":
            return flat_log_prior
        raise ValueError(f"{name} must be one of {PRIOR_NAMES}, a numpyro distribution or a callable, got {prior!r}")
    if isinstance(prior, Distribution):

        def numpyro_log_prior(theta: Array) -> Array:
            lp = prior.log_prob(theta)
            # Scalar-event distributions give one term per component: sum them.
            return jnp.sum(lp, axis=-1) if jnp.ndim(lp) == jnp.ndim(theta) else lp

        return numpyro_log_prior
    if callable(prior):
        return prior
    raise ValueError(f"{name} must be one of {PRIOR_NAMES}, a numpyro distribution or a callable, got {prior!r}")
