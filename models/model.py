"""A sampling problem: an environment, a policy family, a prior, defaults and a success test."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import jax.numpy as jnp

from cameo_mcmc.envs.base import Array, Environment
from cameo_mcmc.envs.grids import optimal_return
from cameo_mcmc.episodes.policy import Policy
from cameo_mcmc.episodes.rollout import rollout
from cameo_mcmc.kernels import registry, specs
from cameo_mcmc.kernels.priors import as_log_prior

KERNELS = registry.KERNELS


@dataclass(frozen=True, eq=False)
class Model:
    """``env``, ``policy``, ``prior`` (name, numpyro distribution or callable), ``defaults``
    (the kernels' hyperparameters) and ``solved(returns)`` with its ``solved_threshold``:
    the mean undiscounted return of evaluation episodes must reach it."""

    name: str
    env: Environment
    policy: Policy  # MLPPolicy (the paper's) or NetworkPolicy (any JAX network)
    prior: Any
    defaults: dict = field(default_factory=dict)
    solved_threshold: float = 0.0
    options: dict = field(default_factory=dict)  # the env keywords: models.get(name, **options)

    @property
    def log_prior(self) -> Callable[[Array], Array]:
        return as_log_prior(self.prior)

    def algorithm(self, kernel: str | None = None, **hyper: Any):
        """The ``SamplingAlgorithm`` of ``kernel``: ``"cameo"`` (Algorithm 2), ``"mcwm"``
        (Algorithm 1), ``"pm"`` (exact pseudo-marginal), or parallel tempering over one of
        them, ``"pt-pm"``, ``"pt-mcwm"``, ``"pt-cameo"`` (``tempering.tempered``: ``hyper``
        may hold ``num_levels``, ``betas``, ``reference``; the ladder is not adapted here,
        ``tempering.sample_tempered`` adapts it); default ``defaults["kernel"]``, else
        ``"cameo"``. ``hyper`` go to the kernel."""
        return specs.build(self, kernel or self.defaults.get("kernel", "cameo"), **hyper)

    def solved(self, returns: Array) -> Array:
        """``returns [..., episode]`` (undiscounted, evaluation episodes) -> solved flag."""
        return jnp.mean(jnp.asarray(returns), axis=-1) >= self.solved_threshold

    def evaluate(self, theta: Array, rng_key: Array, num_episodes: int = 100) -> Array:
        """Undiscounted returns of ``num_episodes`` fresh episodes of pi_theta."""
        return rollout(self.env, self.policy, theta, rng_key, num_episodes).returns(1.0)



grid_optimal_return = optimal_return  # best return on a grid (shortest path)
