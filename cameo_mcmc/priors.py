"""Priors over the flat policy parameters theta.

The paper's box prior (Sec. IV-A): log p(theta) = -(1/D) sum_j 1[|theta_j| > 1] (theta_j^2 - 1)^2,
flat on [-1, 1]^D and pulling back what leaves it (a uniform prior on [-1, 1]^D would cancel
in the MH ratio and leave theta free to grow by a scale factor). Any
``numpyro.distributions.Distribution`` works too, summed over the components of theta.
"""

from __future__ import annotations

from typing import Any, Callable

import jax.numpy as jnp

from .envs.base import Array

LogPrior = Callable[[Array], Array]
PRIOR_NAMES = ("box", "flat")


def box_log_prior(theta: Array) -> Array:
    """The paper's box prior, Sec. IV-A: -(1/D) sum_j 1[|theta_j|>1] (theta_j^2 - 1)^2."""
    excess = jnp.where(jnp.abs(theta) > 1.0, (theta**2 - 1.0) ** 2, 0.0)
    return -jnp.mean(excess, axis=-1)


def flat_log_prior(theta: Array) -> Array:
    """Improper flat prior (the paper's "uniform" baseline): log p = 0."""
    return jnp.zeros(jnp.shape(theta)[:-1], jnp.float32)


def as_log_prior(prior: Any) -> LogPrior:
    """``"box"``, ``"flat"``, a numpyro distribution, or a callable ``theta -> log p``."""
    if isinstance(prior, str):
        if prior == "box":
            return box_log_prior
        if prior == "flat":
            return flat_log_prior
        raise ValueError(f"prior must be one of {PRIOR_NAMES}, a numpyro distribution or a callable, got {prior!r}")
    try:
        from numpyro.distributions import Distribution
    except ImportError:  # pragma: no cover - numpyro is a dependency
        Distribution = ()
    if isinstance(prior, Distribution):

        def numpyro_log_prior(theta: Array) -> Array:
            lp = prior.log_prob(theta)
            # Scalar-event distributions give one term per component: sum them.
            return jnp.sum(lp, axis=-1) if jnp.ndim(lp) == jnp.ndim(theta) else lp

        return numpyro_log_prior
    if callable(prior):
        return prior
    raise ValueError(f"prior must be one of {PRIOR_NAMES}, a numpyro distribution or a callable, got {prior!r}")
