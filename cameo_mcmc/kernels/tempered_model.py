"""Parallel tempering on a model (``kernels.parallel_tempering`` is the kernel): the ladder's
hyperparameters, each level's kernel built from the model's defaults, and the builder the spec
table names (``pt-pm``, ``pt-mcwm``, ``pt-cameo``)."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from blackjax.base import SamplingAlgorithm

from ..envs.base import Array
from ..episodes import engines
from ..episodes.estimators import UtilityEstimator
from ..keys import as_key, stream
from .base import TEMPERABLE, ModelAlgorithm, prior_name
from .cameo_model import configure as _cameo_configure
from .hyperparameters import COMMON_RESETS, CORRELATION, UTILITY, resolve
from .ladder import check_betas, ladder
from .mcwm import MCWM_HYPERPARAMETERS
from .parallel_tempering import TemperingState, build_kernel, init
from .priors import as_log_prior
from .replicas import cameo_replica, pseudo_marginal_replica

__all__ = ["LADDER_HYPERPARAMETERS", "tempered"]


# the ladder's own hyperparameters (``tempered``'s keywords), beside the tempered kernel's
LADDER_HYPERPARAMETERS = ("num_levels", "betas", "min_beta", "reference", "reference_power")


def _is_improper(prior: Any) -> bool:
    return isinstance(prior, str) and prior == "flat"


def _level(model, kernel: str, hyper: dict, reference_fn, reference_power: float):
    """One level's kernel (a ``Replica``), its prior and its hyperparameters' record."""
    if kernel == "cameo":
        config, prior, record = _cameo_configure(model, **hyper)
        return cameo_replica(config, as_log_prior(prior), reference_fn, reference_power), prior, record
    # not for tempered levels: the correlated kernel, and utilities other than the paper's
    # (a level's estimate is the log-mean-exp of beta times the stored per-episode terms)
    allowed = tuple(k for k in MCWM_HYPERPARAMETERS if k not in CORRELATION + UTILITY + COMMON_RESETS)
    h = resolve(model.defaults, {**hyper, "refresh_current": kernel == "mcwm"}, allowed, f"pt-{kernel}")
    prior = h.pop("prior", None) or model.prior
    h["engine"] = engines.resolve(h.get("engine", "auto"), model.env)
    estimator = UtilityEstimator(model.env, model.policy, h["num_episodes"], h["temperature"], h["gamma"],
                                 engine=h["engine"])
    replica = pseudo_marginal_replica(
        estimator.log_terms, h["sigma"], refresh_current=kernel == "mcwm",
        logprior_fn=as_log_prior(prior), reference_fn=reference_fn, has_aux=True,
        reference_power=reference_power)
    return replica, prior, {**h, "prior": prior_name(prior)}


def tempered(model, kernel: str = "pm", *, num_levels: int = 8, betas: Any = None,
             min_beta: float = 1e-3, reference: Any = None, reference_power: float = 1.0,
             **hyper: Any):
    """NRPT over ``kernel`` ("pm": exact pseudo-marginal, "mcwm", "cameo") on ``model``, a
    ``SamplingAlgorithm`` for ``sample`` whose chains are the beta = 1 replicas.

    ``betas`` (increasing, ending at 1) or ``num_levels`` levels of a geometric ladder from
    ``min_beta`` (then ``adapt`` for equal swap rates); ``reference``: a proper prior spec
    (e.g. ``"normal:2"``) q, level k targeting p q^((1 - beta_k)^a) E[exp(beta_k G / T)] with
    a = ``reference_power`` (1: the linear path; None: the prior untempered, and a flat prior
    then needs beta_1 > 0). ``hyper`` go to the kernel
    (defaults: the model's). The hotter levels start from the policy's init draws.

    Parameters
    ----------
    model : Model
        Its ``defaults`` fill what is not given.
    kernel : {"pm", "mcwm", "cameo"}
        Every level's kernel (``cameo``: the paper's); ``hyper`` are its hyperparameters.
    num_levels, betas, min_beta, reference, reference_power
        The ladder, as above (``LADDER_HYPERPARAMETERS``).

    Returns
    -------
    ModelAlgorithm
        A per-chain kernel whose state holds the chain's K replicas (``replica``: one level's
        kernel, for ``retemper`` and the ladder's adaptation).
    """
    if kernel not in TEMPERABLE:
        raise ValueError(f"kernel must be one of {TEMPERABLE}, got {kernel!r}")
    if isinstance(reference_power, bool) or not isinstance(reference_power, (int, float)) \
            or not 0 < reference_power < float("inf"):
        raise ValueError(f"reference_power must be a finite number > 0, got {reference_power!r}")
    b = check_betas(ladder(num_levels, min_beta) if betas is None else betas)
    reference_fn = None if reference is None else as_log_prior(reference, "reference")
    if reference is not None and _is_improper(reference):
        raise ValueError("reference must be a proper distribution (e.g. 'normal:2' or 'box'), not 'flat'")
    replica, prior, record = _level(model, kernel, hyper, reference_fn, reference_power)
    if b[0] == 0.0 and reference is None and _is_improper(prior):
        raise ValueError("beta_1 = 0 with the flat prior is an improper level: give beta_1 > 0 "
                         "(min_beta) or a proper reference (e.g. reference='normal:2')")
    betas_j = jnp.asarray(b, jnp.float32)
    K = len(b)

    def init_fn(position: Array, rng_key: Array) -> TemperingState:
        model.policy.check_theta(position)
        rng_key = as_key(rng_key)
        if K == 1:
            return init(replica, position[None], rng_key, betas_j)
        k_pos = stream(rng_key, "tempering-positions")
        hotter = jax.vmap(model.policy.init)(jax.random.split(k_pos, K - 1))
        return init(replica, jnp.concatenate([hotter, position[None]], axis=0), rng_key, betas_j)

    record = {**record, "betas": [float(x) for x in b], "num_levels": K,
              "reference_power": float(reference_power),
              "reference": None if reference is None else
              prior_name(reference)}
    algorithm = ModelAlgorithm(SamplingAlgorithm(init_fn, build_kernel(replica)), model, f"pt-{kernel}", record,
                               replica=replica)
    return algorithm
