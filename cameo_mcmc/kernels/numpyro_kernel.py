"""Use any of our kernels from ``numpyro.infer.MCMC``.

    kernel = NumpyroKernel(cameo_mcmc.mcwm(models.get("cartpole")))
    mcmc = MCMC(kernel, num_warmup=0, num_samples=K, num_chains=C, chain_method="vectorized")
    mcmc.run(rng_key)                  # init_params=[C, D] optional for model kernels
    idata = arviz.from_numpyro(mcmc)   # posterior variable "theta"

The samples are ``{"theta": position}``. Extra fields for ``mcmc.run(extra_fields=...)``:
``accept_prob`` (ArviZ reads it as ``acceptance_rate``), ``is_accepted``,
``log_estimate`` and ``log_prior``. There is no warm-up adaptation: these kernels have a
fixed proposal scale, so ``num_warmup`` steps are simply discarded.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from blackjax.base import SamplingAlgorithm
from numpyro.infer.mcmc import MCMCKernel

from ..envs.base import Array
from .base import check_algorithm

__all__ = ["NumpyroKernel", "NumpyroKernelState"]


class NumpyroKernelState(NamedTuple):
    """One chain as numpyro's ``MCMC`` sees it.

    Attributes
    ----------
    z : dict
        ``{"theta": position}``: numpyro's sample field.
    inner : pytree
        The wrapped kernel's state.
    accept_prob, is_accepted, log_estimate, log_prior : Array
        The extra fields ``mcmc.run(extra_fields=...)`` can collect (NaN where the wrapped
        state has no such field).
    rng_key : Array
        The next step's key.
    """

    z: dict
    inner: Any
    accept_prob: Array
    is_accepted: Array
    log_estimate: Array
    log_prior: Array
    rng_key: Array


class NumpyroKernel(MCMCKernel):
    """One of our per-chain kernels as a ``numpyro.infer.MCMCKernel`` (module docstring).

    Parameters
    ----------
    algorithm : SamplingAlgorithm
        A per-chain kernel (a population kernel is refused in one line); a model's draws its
        initial positions from its policy when ``init_params`` is not given.
    """

    sample_field = "z"

    def __init__(self, algorithm: SamplingAlgorithm):
        check_algorithm(algorithm, population=False)  # numpyro's MCMC steps one chain at a time
        self.algorithm = algorithm
        self.model = None  # no numpyro model: the target is the kernel's own (for ArviZ)
        self._batched = False

    def _init_one(self, rng_key, init_params):
        k_pos, k_init, k_next = jax.random.split(rng_key, 3)
        if init_params is None:
            model = getattr(self.algorithm, "model", None)
            if model is None:
                raise ValueError("init_params is required for a generic kernel (no model to draw from)")
            init_params = model.policy.init(k_pos)
        inner = self.algorithm.init(jnp.asarray(init_params), k_init)
        return self._wrap(inner, jnp.float32(1.0), jnp.bool_(True), k_next)

    @staticmethod
    def _wrap(inner, accept_prob, is_accepted, rng_key):
        return NumpyroKernelState(
            {"theta": inner.position}, inner, accept_prob, is_accepted,
            getattr(inner, "log_estimate", jnp.float32(jnp.nan)),
            getattr(inner, "log_prior", jnp.float32(jnp.nan)), rng_key,
        )

    def _sample_one(self, state):
        key, k_next = jax.random.split(state.rng_key)
        inner, info = self.algorithm.step(key, state.inner)
        return self._wrap(inner, info.acceptance_rate, info.is_accepted, k_next)

    def init(self, rng_key, num_warmup, init_params, model_args, model_kwargs):
        if isinstance(init_params, dict):
            init_params = init_params["theta"]
        self._batched = jnp.ndim(rng_key) > (0 if jax.dtypes.issubdtype(rng_key.dtype, jax.dtypes.prng_key) else 1)
        if self._batched:
            if init_params is None:
                return jax.vmap(lambda k: self._init_one(k, None))(rng_key)
            return jax.vmap(self._init_one)(rng_key, init_params)
        return self._init_one(rng_key, init_params)

    def sample(self, state, model_args, model_kwargs):
        if self._batched:
            return jax.vmap(self._sample_one)(state)
        return self._sample_one(state)

    def postprocess_fn(self, model_args, model_kwargs):
        return lambda z: z
