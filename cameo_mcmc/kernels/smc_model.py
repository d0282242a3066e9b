"""Tempered SMC on a model (``cm.smc``, kernel ``smc``): the episodes as the noisy estimator of
``kernels.smc``, the model's prior and utility, and the schedule of the episodes' number.

A particle's auxiliary variables are the standard normals of its episodes' actions and its
episodes' resets. The resets are drawn fresh at every evaluation (``resets="stratified"``, the
default: a Latin hypercube over each block of ``initial_episodes`` episodes, so the estimate does
not hinge on how many easy start states an evaluation drew; ``"fresh"``: independent) or are
driven by the noise u and moved with it (``"common"``: correlated resets let the selection pick
particles whose episodes started in easy states, docs/design.md; ``"common-stratified"``: the
stratified law, its Latin hypercube driven by u, ``latin_uniforms``, so the moves correlate the
starts and every state of u keeps one start in every stratum: the target is the stratified
one). With stratified resets the exp-mean target is E[exp(mean_i G_i / T)] over the stratified law of the N starts: less
risk-seeking than over independent ones.

q0, where the population starts, is N(0, s^2 I): the prior itself where it is ``"normal:S"``,
else s is the policy's ``init_scale`` (``initial_scale``), and the levels bridge q0 to the
prior too (a q0 much narrower than the prior confines the early levels: on Pendulum,
q0 = N(0, 0.3^2) under an N(0, 10^2) prior ended at a median -949 where starting from the
prior gave -190, docs/smc.md). The population anneals from q0 to p(theta) q(u) U_hat(theta, u) at the
target's T and N; N starts at ``initial_episodes`` and grows at a level (``smc.extend``) while
the jackknife sd of lambda * l at the particles exceeds ``noise_sd`` (``next_num_episodes``), and
is N by the last level.

Hyperparameters of ``smc``: ``temperature`` T and ``num_episodes`` N of the target; ``utility``
(``"exp-mean"`` by default: the levels are temperatures; ``"mean-exp"``: powers of U_hat);
``gamma``; ``prior``; ``num_particles`` M; ``initial_episodes`` (N at the start, default
N: no growth; starting Pendulum at 5 of 10 was worse, docs/smc.md); ``target_ess`` (the
share of the ESS a level keeps, in (0, 1));
``num_moves`` (MH moves a level); ``final_moves`` (at the target, after the last level);
``correlation`` rho in [0, 1) (the Crank-Nicolson step of the actions' normals);
``resets`` (module docstring: ``"stratified"``, ``"fresh"`` or ``"common"``); ``noise_sd``
(the sd of lambda * l the episodes' growth keeps); ``initial_scale`` (s of q0); ``max_levels``;
``max_env_steps`` (a population's budget: its levels stop when it is spent, short of the
target if need be, and ``reached_target`` says so; at the target a round of final moves starts
only if the last round's env steps fit in what is left; default None); ``waste_free`` (P: each
level resamples M / P ancestors and keeps all P states of their chains of P - 1 moves,
Dau & Chopin 2022; a final round is such a level at the target; default None); ``moves``
(``"joint"``: theta' and u' together, the resets drawn anew at each evaluation; ``"split"``:
theta' with u fixed, then u' with theta fixed, the resets stored in u); ``curiosity``
(None, or ``"counts"``: visit counts shared by the population in the early levels,
``counts_exploration``; ``curiosity_options`` as ``episodes.novelty.make``'s),
``curiosity_weight`` (w at lambda = 0), ``explore_until`` (the lambda where w reaches 0) and
``explore_levels`` (the fewest levels it takes to get there).
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..episodes import engines, novelty
from ..episodes.estimators import UTILITIES
from . import smc as core
from .base import ModelAlgorithm, prior_name
from .hyperparameters import (CORRELATION, CURIOSITY, CURIOSITY_OPTIONS, ENGINE, PRIOR, TARGET, UTILITY, choice,
                              count, merge, number, positive, unit_interval)
from .priors import _parameter as prior_parameter
from .priors import as_log_prior
from .smc_estimator import COUNTS_SEED, latin_uniforms, model_estimator

__all__ = ["SMC_HYPERPARAMETERS", "SMCAlgorithm", "counts_exploration", "initial_scale_of", "latin_uniforms", "next_num_episodes",
           "smc"]

SMC_OWN = ("num_particles", "initial_episodes", "target_ess", "num_moves", "final_moves", "resets", "noise_sd",
           "initial_scale", "max_levels", "max_env_steps", "waste_free", "moves", "explore_until", "explore_levels")
SMC_HYPERPARAMETERS = TARGET + PRIOR + UTILITY + SMC_OWN[:5] + CORRELATION + SMC_OWN[5:12] + CURIOSITY + \
    CURIOSITY_OPTIONS + SMC_OWN[12:] + ENGINE
RESETS = ("stratified", "fresh", "common", "common-stratified")
MOVES = ("joint", "split")  # (theta, u) together; theta with u fixed, then u (kernels.smc.mutate)
MODEL_DEFAULTS = TARGET + UTILITY  # read from model.defaults
SMC_DEFAULTS = dict(num_particles=128, initial_episodes=None, target_ess=0.9, num_moves=5, final_moves=40,
                    correlation=0.99, resets="stratified", noise_sd=1.2, initial_scale=None, max_levels=200,
                    max_env_steps=None, waste_free=None, moves="joint",
                    curiosity=None, curiosity_weight=10.0, curiosity_options=None, explore_until=0.5, explore_levels=20,
                    utility="exp-mean", engine="auto")


class SMCAlgorithm(NamedTuple):
    """A tempered SMC sampler: the pieces ``sampling.smc_driver.sample_smc`` runs.

    Attributes
    ----------
    init : callable
        ``init(rng_key) -> (SMCState, env_steps)``: q0's particles and their first episodes.
    step : callable
        ``step(rng_key, state, max_tempering) -> (state, SMCInfo)``: one level (jitted).
    extend : callable
        ``extend(rng_key, state, num_new) -> (state, SMCInfo)``: more episodes at a level.
    noise_sd : callable
        ``noise_sd(state) -> [M]``: the jackknife sd of l at each particle.
    estimator : NoisyEstimator
    num_particles, num_episodes, initial_episodes, num_moves, final_moves, max_levels : int
    target_sd : float
        ``noise_sd``, the sd of lambda * l the episodes' growth keeps.
    temperature : float
        The target's T (level lambda's is T / lambda for ``exp-mean``).
    max_env_steps : int, optional
        A population's env-step budget.
    """

    anneals = True  # kernels.base.is_smc

    init: Callable
    step: Callable
    extend: Callable
    noise_sd: Callable
    estimator: core.NoisyEstimator
    num_particles: int
    num_episodes: int
    initial_episodes: int
    num_moves: int
    final_moves: int
    max_levels: int
    target_sd: float
    temperature: float
    max_env_steps: int | None = None


def initial_scale_of(policy: Any, prior: Any = None) -> float:
    """s of q0 = N(0, s^2 I): a ``"normal:S"`` prior's S (q0 is then the prior, and the levels
    temper the utility alone), else the policy's ``init_scale`` (a Gaussian policy's mean
    network's).

    Parameters
    ----------
    policy : Policy
    prior : str, distribution or callable, optional
        The target's prior.

    Returns
    -------
    float
    """
    scale = prior_parameter(prior, "normal") if isinstance(prior, str) else None  # priors' own parser
    if scale is not None:
        return scale
    for obj in (policy, getattr(policy, "mean_network", None)):
        s = getattr(obj, "init_scale", None)
        if s is not None:
            return float(s)
    return 1.0


def next_num_episodes(n: int, final: int, tempering: float, sd: np.ndarray, target_sd: float) -> int:
    """The episodes a particle should have at ``tempering``: n while the median of
    lambda * sd(l) is at most ``target_sd``, else 2n (one compiled program per doubling), never
    beyond ``final``; at lambda = 1 doubled until ``final``.

    Parameters
    ----------
    n, final : int
        The episodes now and at the target.
    tempering : float
        lambda.
    sd : numpy.ndarray
        ``[M]`` the jackknife sd of l at the particles (N episodes each).
    target_sd : float

    Returns
    -------
    int
    """
    if n >= final:
        return n
    if tempering >= 1.0:
        return min(final, 2 * n)
    s = tempering * float(np.median(sd[np.isfinite(sd)])) if np.any(np.isfinite(sd)) else 0.0
    return n if s <= target_sd else min(final, 2 * n)


def smc(model, **hyper: Any) -> ModelAlgorithm:
    """Adaptive tempered SMC from q0 to the model's target (module docstring, ``kernels.smc``).

    Hyperparameters: the module docstring's list; defaults ``model.defaults["smc"]``, then the
    model's ``MODEL_DEFAULTS``, then ``SMC_DEFAULTS``.

    Parameters
    ----------
    model : Model
        Its ``defaults`` (and ``defaults["smc"]``) fill what is not given.
    **hyper
        ``SMC_HYPERPARAMETERS`` (``kernels.specs.SPECS["smc"]``), as above.

    Returns
    -------
    ModelAlgorithm
        ``kernel_name`` "smc"; its ``algorithm`` an ``SMCAlgorithm``.
    """
    h, prior = _resolve(model, hyper)
    h["engine"] = engines.resolve(h["engine"], model.env, None if h["curiosity"] is None else "the novelty counts")
    log_prior = as_log_prior(prior)
    ess, rho, s0 = h["target_ess"], h["correlation"], h["initial_scale"]
    counts = None if h["curiosity"] is None else novelty.make("counts", model.env, **(h["curiosity_options"] or {}))
    estimator = model_estimator(model, h["temperature"], h["gamma"], h["utility"], h["resets"],
                                h["initial_episodes"], stored=h["moves"] == "split", counts=counts,
                                engine=h["engine"])
    exploration = None if counts is None else counts_exploration(counts, h["curiosity_weight"], h["explore_until"],
                                                                 h["explore_levels"])
    d = int(model.policy.num_params)
    log_q0 = _gaussian_log_density(s0, d)
    m = h["num_particles"]
    kernel = core.build_kernel(estimator, log_prior, log_q0, target_ess=ess, num_moves=h["num_moves"],
                               correlation=rho, waste_free=h["waste_free"], split=h["moves"] == "split",
                               exploration=exploration)

    def init(rng_key):
        k_theta, k_state = jax.random.split(rng_key)
        positions = s0 * jax.random.normal(k_theta, (m, d), jnp.float32)
        return core.init(positions, k_state, estimator, log_prior, log_q0, h["initial_episodes"],
                         core.initial_scale(d), exploration)

    extend = lambda rng_key, state, num_new: core.extend(rng_key, state, num_new, estimator)  # noqa: E731
    noise_sd = lambda state: jax.vmap(lambda v: core.jackknife_sd(estimator.log_estimate, v))(state.values)  # noqa: E731

    moves = h["waste_free"] - 1 if h["waste_free"] else h["num_moves"]  # a level's moves of a chain
    algorithm = SMCAlgorithm(init, kernel, extend, noise_sd, estimator, m, h["num_episodes"],
                             h["initial_episodes"], moves, h["final_moves"], h["max_levels"],
                             h["noise_sd"], h["temperature"], h["max_env_steps"])
    return ModelAlgorithm(algorithm, model, "smc", {**h, "prior": prior_name(prior)})


def _resolve(model, hyper: dict) -> tuple[dict, Any]:
    """The hyperparameters (``smc``'s docstring) merged and checked, and the prior."""
    defaults = {**SMC_DEFAULTS, **{k: v for k, v in model.defaults.items() if k in MODEL_DEFAULTS},
                **model.defaults.get("smc", {})}
    h = merge(defaults, hyper, SMC_HYPERPARAMETERS, "smc")
    h["temperature"] = positive("temperature", h["temperature"])
    h["num_episodes"] = count("num_episodes", h["num_episodes"])
    h["gamma"] = number("gamma", h["gamma"])
    h["utility"] = choice("utility", h["utility"], UTILITIES)
    m = h["num_particles"]
    if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 2:
        raise ValueError(f"num_particles must be an integer >= 2 (a population), got {m!r}")
    h["num_particles"] = int(m)
    n0 = h["initial_episodes"] if h["initial_episodes"] is not None else h["num_episodes"]
    h["initial_episodes"] = min(count("initial_episodes", n0), h["num_episodes"])
    ess = number("target_ess", h["target_ess"], "a number in (0, 1)")
    if not 0.0 < ess < 1.0:
        raise ValueError(f"target_ess must be in (0, 1) (the share of the ESS a level keeps), got {h['target_ess']!r}")
    h["target_ess"] = ess
    h["num_moves"] = count("num_moves", h["num_moves"])
    h["final_moves"] = 0 if h["final_moves"] == 0 else count("final_moves", h["final_moves"])
    rho = unit_interval("correlation", 0.0 if h["correlation"] is None else h["correlation"])
    if rho >= 1.0:
        raise ValueError(f"correlation must be in [0, 1) (1 never moves the episodes' noise), got {rho!r}")
    h["correlation"] = rho
    h["resets"] = choice("resets", h["resets"], RESETS)
    h["moves"] = choice("moves", h["moves"], MOVES)
    if h["resets"] in ("stratified", "common-stratified") and h["num_episodes"] % h["initial_episodes"]:
        raise ValueError(f"num_episodes ({h['num_episodes']}) must be a multiple of initial_episodes "
                         f"({h['initial_episodes']}) with resets={h['resets']!r} (the episodes grow in whole blocks)")
    h["noise_sd"] = positive("noise_sd", h["noise_sd"])
    h["max_levels"] = count("max_levels", h["max_levels"])
    if h["max_env_steps"] is not None:
        h["max_env_steps"] = count("max_env_steps", h["max_env_steps"])
    if h["waste_free"] is not None:
        p = count("waste_free", h["waste_free"])
        if p < 2 or h["num_particles"] % p:
            raise ValueError(f"waste_free (the states a chain keeps) must be an integer >= 2 dividing "
                             f"num_particles ({h['num_particles']}), got {h['waste_free']!r}")
        h["waste_free"] = p
    prior = h.pop("prior", None) or model.prior
    as_log_prior(prior)  # a bad prior is an error here, before anything is traced
    s0 = initial_scale_of(model.policy, prior) if h["initial_scale"] is None else positive(
        "initial_scale", h["initial_scale"])
    h["initial_scale"] = s0
    if h["curiosity"] is not None:
        if h["curiosity"] != "counts":
            raise ValueError(f"curiosity must be None or 'counts' for smc (visit counts shared by the population), "
                             f"got {h['curiosity']!r}")
        if h["initial_episodes"] != h["num_episodes"] or h["waste_free"] is not None:
            raise ValueError("curiosity with smc takes a fixed number of episodes (initial_episodes = "
                             "num_episodes) and no waste_free")
        h["curiosity_weight"] = positive("curiosity_weight", h["curiosity_weight"])
        until = number("explore_until", h["explore_until"], "a number in (0, 1)")
        if not 0.0 < until < 1.0:
            raise ValueError(f"explore_until (the lambda at which the curiosity weight reaches 0) must be in (0, 1), "
                             f"got {h['explore_until']!r}")
        h["explore_until"] = until
        h["explore_levels"] = count("explore_levels", h["explore_levels"])
    return h, prior


def _gaussian_log_density(scale: float, d: int) -> Callable:
    const = -0.5 * d * math.log(2 * math.pi * scale ** 2)
    return lambda theta: const - 0.5 * jnp.sum(theta ** 2) / scale ** 2


def counts_exploration(counts, weight: float, until: float, levels: int = 20) -> core.Exploration:
    """Visit counts shared by the population as ``kernels.smc.Exploration``: B = sum over the
    keys a particle's episodes visited of 1 / sqrt(1 + n), n updated from every particle's
    visits at each level; w(lambda) = weight * (1 - lambda / until) until ``until``, then 0,
    over at least ``levels`` levels (lambda's step at most until / levels while w > 0).

    Parameters
    ----------
    counts : episodes.novelty.Counts
    weight : float
    until : float
    levels : int

    Returns
    -------
    Exploration
    """
    start = counts.init(jax.random.key(COUNTS_SEED))

    def visited(extras):
        return jnp.max(extras["visited"].astype(jnp.float32), axis=-2)  # over the particle's episodes

    return core.Exploration(
        init=lambda rng_key: start,
        bonus=lambda state, extras: counts.bonus(state, visited(extras)),
        update=lambda state, rng_key, extras: counts.update(state, rng_key, visited(extras)),
        weight=lambda lam: weight * jnp.maximum(0.0, 1.0 - lam / until), max_step=until / levels)


