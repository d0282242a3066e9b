"""CAMEO: Curiosity Augmented Metropolis for Exploratory Optimal Policies (paper Algorithm 2).

A random-walk MH kernel over flat policy parameters theta whose state carries the curiosity
network Phi. Each step:

1. propose theta' = theta + sigma_p * N(0, I);
2. get the current point's N episodes: fresh ones (``refresh_current=True``, the paper's
   Algorithm 2) or the stored ones (``False``);
3. score both points with the *same* Phi: R(tau) = mu G(tau) + lambda L(tau), with
   lambda = 1 - mu (the paper's Eq. 5) unless ``curiosity_weight`` sets it (mu = 1 and
   lambda > 0 adds curiosity without changing the extrinsic temperature: under Eq. 5 a
   small L makes mu act as a temperature, G at T / mu);
   log U = logsumexp(R / T) - log N; the current point's L is re-evaluated with the
   current Phi every step, because Phi changes;
   the proposal is scored on N fresh episodes (``evaluation="rollout"``), on the current
   point's episodes by importance sampling (``"bootstrap"``, Sec. IV-B, N episodes per step
   instead of 2N, with a fallback to fresh episodes when the weights' ESS is too low), or
   by the first-order TD estimator (``"td"``, see ``bootstrap``);
4. accept with probability min(1, p(theta') U(theta') / (p(theta) U(theta)));
5. train Phi on the proposal's episodes (the paper) or the accepted point's; under
   "bootstrap"/"td" the proposal has no episodes of its own unless the step fell back, and
   its "episodes" are theta's (the importance sample).

Because Phi learns, CAMEO's target moves along the chain: it is adaptive MCMC, and R-hat or
ESS describe the chain, not a fixed posterior. ``freeze_after=k`` stops training at step k;
from then on the target is fixed, and with ``refresh_current=False`` and
``evaluation="rollout"`` the chain is an exact pseudo-marginal chain on
f(theta) ∝ p(theta) E[exp((mu G + (1 - mu) L_Phi) / T)] — the way to obtain samples with a
well-defined stationary law (sample with Phi learning, then freeze and sample again).
With mu = 1 and no curiosity the kernel is the MCwM kernel of ``cameo_mcmc.mcwm``, step for
step under the same keys.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from blackjax.base import SamplingAlgorithm
from blackjax.mcmc.random_walk import normal as normal_step

from . import bootstrap as bs
from . import curiosity as curiosity_net
from . import hyperparameters as hp
from .acceptance import metropolis_hastings
from .envs.base import Array, Environment
from .keys import as_key, stream
from .estimators import log_mean_exp_utility
from .mcwm import resolve
from .policy import MLPPolicy
from .priors import as_log_prior
from .pseudo_marginal import check_sigma
from .rollout import Trajectories, rollout
from .sampler import ModelSamplingAlgorithm, with_model

EVALUATIONS = ("rollout", "bootstrap", "td")
CAMEO_HYPERPARAMETERS = (
    "sigma", "temperature", "num_episodes", "gamma", "mu", "refresh_current", "prior",
    "evaluation", "curiosity", "freeze_after", "ess_threshold", "self_normalised",
    "curiosity_weight",
)


class CAMEOState(NamedTuple):
    position: Array  # theta [D]
    log_prior: Array
    trajectories: Trajectories  # the current point's N episodes (behaviour policy pi_theta)
    curiosity: curiosity_net.CuriosityState | None  # Phi's parameters, optimiser state, normaliser
    value: bs.LinearValue  # V of pi_theta for evaluation="td" (refitted every step)
    step: Array  # int32, MH steps taken (for freeze_after)


class CAMEOInfo(NamedTuple):
    acceptance_rate: Array
    is_accepted: Array
    is_nonfinite: Array  # a non-finite estimate or prior: the step rejected
    current_log_utility: Array
    proposal_log_utility: Array
    current_mean_return: Array  # undiscounted, over the episodes scored
    proposal_mean_return: Array  # (IS estimate under "bootstrap"/"td" without fallback)
    current_curiosity_error: Array  # mean L over the current point's episodes
    proposal_curiosity_error: Array
    current_mean_length: Array
    proposal_mean_length: Array
    log_prior: Array  # of the current point
    proposal_log_prior: Array
    bootstrap_ess: Array  # ESS of the IS weights (NaN under "rollout")
    used_fallback: Array  # bootstrap/td fell back to fresh episodes this step
    curiosity_loss: Array  # Phi's training loss this step (NaN if not trained)
    curiosity_nonfinite: Array  # a non-finite Phi update was skipped
    curiosity_trained: Array
    curiosity_reset: Array  # L was non-finite or beyond max_error: scored without L, Phi reset
    env_steps: Array  # int32, env steps simulated this step


@dataclass(frozen=True)
class CAMEOConfig:
    env: Environment
    policy: MLPPolicy
    sigma: Any
    temperature: float
    num_episodes: int
    gamma: float
    mu: float
    curiosity_weight: float  # lambda in R = mu G + lambda L (1 - mu: the paper's)
    refresh_current: bool
    evaluation: str
    curiosity: curiosity_net.Curiosity | None
    freeze_after: int | None
    ess_threshold: float
    self_normalised: bool


def _mean_length(traj: Trajectories) -> Array:
    return jnp.mean(traj.lengths.astype(jnp.float32))


def init(config: CAMEOConfig, position: Array, rng_key: Array, logprior_fn) -> CAMEOState:
    """N episodes at ``position`` and a fresh Phi."""
    k_roll, k_phi = jax.random.split(as_key(rng_key))
    traj = rollout(config.env, config.policy, position, k_roll, config.num_episodes)
    phi = None
    if config.curiosity is not None:
        phi = curiosity_net.init(config.curiosity, k_phi, config.env.obs_size, config.env.num_actions)
    return CAMEOState(
        position, jnp.asarray(logprior_fn(position), jnp.float32), traj, phi,
        bs.init_value(config.env.obs_size), jnp.int32(0),
    )


def score(config: CAMEOConfig, phi: curiosity_net.CuriosityState | None, traj: Trajectories):
    """(G, L, R = mu G + lambda L) of each episode in ``traj``, L under ``phi``."""
    G = traj.returns(config.gamma)
    L = (curiosity_net.errors(config.curiosity, phi, traj, config.env.num_actions) if phi is not None
         else jnp.zeros(G.shape[-1]))
    return G, L, config.mu * G + config.curiosity_weight * L


def build_kernel(config: CAMEOConfig):
    """``kernel(rng_key, state, logprior_fn, inverse_temperature=1.0) -> (state, info)``.

    ``inverse_temperature`` beta tempers the utility: U = exp(beta R / T) (the temperature
    T / beta), what a parallel-tempering level runs (``cameo_mcmc.tempering``); beta = 1 is
    the kernel above, bit for bit."""
    env, policy, N, mu, gamma = (config.env, config.policy, config.num_episodes,
                                 config.mu, config.gamma)
    lam = config.curiosity_weight
    A = env.num_actions

    def kernel(rng_key: Array, state: CAMEOState, logprior_fn,
               inverse_temperature: Array | float = 1.0) -> tuple[CAMEOState, CAMEOInfo]:
        rng_key = as_key(rng_key)
        temperature = config.temperature / inverse_temperature
        score_ = lambda phi, traj: score(config, phi, traj)  # noqa: E731

        def broken(L, where=True):  # a blown-up Phi: L not finite or beyond max_error
            if config.curiosity is None:
                return jnp.bool_(False)
            return where & ~jnp.all(jnp.isfinite(L) & (jnp.abs(L) <= config.curiosity.max_error))
        key_proposal, key_accept = jax.random.split(rng_key, 2)
        key_estimate, key_refresh = jax.random.split(stream(rng_key, "estimate"), 2)  # as pseudo_marginal
        key_train = stream(rng_key, "train")

        theta = state.position
        new_theta = theta + normal_step(config.sigma)(key_proposal, theta)
        new_log_prior = jnp.asarray(logprior_fn(new_theta), jnp.float32)

        fresh_current = config.refresh_current or config.evaluation != "rollout"
        if fresh_current:
            cur_traj = rollout(env, policy, theta, key_refresh, N)
        else:
            cur_traj = state.trajectories
        phi = state.curiosity
        G_cur, L_cur, R_cur = score_(phi, cur_traj)
        value = state.value
        if config.evaluation == "rollout":
            prop_traj = rollout(env, policy, new_theta, key_estimate, N)
            G_p, L_p, R_p = score_(phi, prop_traj)
            reset = broken(L_cur) | broken(L_p)
        else:
            reset = broken(L_cur)
        # A blown-up Phi: this step is scored on G alone (both points alike), Phi is reset below.
        L_cur = jnp.where(reset, 0.0, L_cur)
        R_cur = jnp.where(reset, mu * G_cur, R_cur)
        log_u_cur = log_mean_exp_utility(R_cur, temperature)

        if config.evaluation == "rollout":
            L_p = jnp.where(reset, 0.0, L_p)
            R_p = jnp.where(reset, mu * G_p, R_p)
            log_u_new = log_mean_exp_utility(R_p, temperature)
            prop_return = jnp.mean(prop_traj.returns(1.0))
            prop_error, prop_length = jnp.mean(L_p), _mean_length(prop_traj)
            ess, fallback = jnp.float32(jnp.nan), jnp.bool_(False)
        else:
            log_w = bs.log_weights(policy, new_theta, cur_traj)
            ess = bs.effective_sample_size(log_w)
            fallback = ess < config.ess_threshold * N
            if config.evaluation == "bootstrap":
                log_u_is = bs.log_is_utility(log_w, R_cur, temperature, config.self_normalised)
                ret_is = bs.is_mean(log_w, cur_traj.returns(1.0))
                err_is = bs.is_mean(log_w, L_cur)  # the IS estimate the target used
            else:  # "td": first-order return estimate on theta's episodes
                value = bs.fit_value(cur_traj, gamma)
                G_td = bs.td_first_order_returns(policy, new_theta, cur_traj, value, gamma)
                # The proposal's L is theta's L, unweighted (zeroth order): what is reported too.
                log_u_is = log_mean_exp_utility(mu * G_td + lam * L_cur, temperature)
                ret_is = jnp.mean(G_td) if gamma == 1.0 else bs.is_mean(log_w, cur_traj.returns(1.0))
                err_is = jnp.mean(L_cur)
            fresh = rollout(env, policy, new_theta, key_estimate, N, active=fallback)
            G_f, L_f, R_f = score_(phi, fresh)
            late = broken(L_f, fallback) & ~reset  # only the fallback episodes' L blew up
            L_f, R_f = jnp.where(late, 0.0, L_f), jnp.where(late, mu * G_f, R_f)
            log_u_cur = jnp.where(late, log_mean_exp_utility(mu * G_cur, temperature), log_u_cur)
            reset = reset | late
            log_u_new = jnp.where(fallback, log_mean_exp_utility(R_f, temperature), log_u_is)
            prop_return = jnp.where(fallback, jnp.mean(fresh.returns(1.0)), ret_is)
            prop_error = jnp.where(fallback, jnp.mean(L_f), err_is)
            prop_length = jnp.where(fallback, _mean_length(fresh),
                                    bs.is_mean(log_w, cur_traj.lengths.astype(jnp.float32)))
            # The proposal's own episodes if it got some, else theta's (the IS sample).
            prop_traj = jax.tree.map(lambda f, c: jnp.where(fallback, f, c), fresh, cur_traj)

        (new_position, new_lp), accepted, p_accept, nonfinite = metropolis_hastings(
            key_accept, log_u_new, new_log_prior, log_u_cur, state.log_prior,
            (theta, state.log_prior), (new_theta, new_log_prior))
        pick = lambda a, b: jax.tree.map(lambda x, y: jnp.where(accepted, x, y), a, b)  # noqa: E731
        kept_traj = pick(prop_traj, cur_traj)

        # Phi's update, after the MH test: on the proposal's episodes (paper) or the kept ones.
        phi_loss, phi_bad, trained = jnp.float32(jnp.nan), jnp.bool_(False), jnp.bool_(False)
        if phi is not None:
            fresh_phi = curiosity_net.init(config.curiosity, stream(rng_key, "reset"), env.obs_size, A)
            phi = jax.tree.map(lambda f, p: jnp.where(reset, f, p), fresh_phi, phi)
            enabled = jnp.bool_(True) if config.freeze_after is None else state.step < config.freeze_after
            enabled = enabled & ~reset
            scored = jnp.concatenate([L_cur, L_p]) if config.evaluation == "rollout" else L_cur
            phi = curiosity_net.update_error_scale(config.curiosity, phi, scored, enabled)
            train_traj = prop_traj if config.curiosity.train_on == "proposal" else kept_traj
            phi, upd = curiosity_net.update(config.curiosity, phi, key_train, train_traj, A, enabled)
            phi_loss, phi_bad, trained = upd.loss, upd.nonfinite, enabled

        steps_run = jnp.sum(cur_traj.lengths) * fresh_current
        if config.evaluation == "rollout":
            steps_run = steps_run + jnp.sum(prop_traj.lengths)
        else:
            steps_run = steps_run + jnp.sum(fresh.lengths)
        new_state = CAMEOState(new_position, new_lp, kept_traj, phi, value, state.step + 1)
        info = CAMEOInfo(
            acceptance_rate=p_accept, is_accepted=accepted, is_nonfinite=nonfinite,
            current_log_utility=log_u_cur, proposal_log_utility=log_u_new,
            current_mean_return=jnp.mean(cur_traj.returns(1.0)), proposal_mean_return=prop_return,
            current_curiosity_error=jnp.mean(L_cur), proposal_curiosity_error=prop_error,
            current_mean_length=_mean_length(cur_traj), proposal_mean_length=prop_length,
            log_prior=state.log_prior, proposal_log_prior=new_log_prior,
            bootstrap_ess=ess, used_fallback=fallback,
            curiosity_loss=phi_loss, curiosity_nonfinite=phi_bad, curiosity_trained=trained,
            curiosity_reset=reset,
            env_steps=steps_run.astype(jnp.int32),
        )
        return new_state, info

    return kernel


def _curiosity_config(value: Any) -> curiosity_net.Curiosity | None:
    if value is None or value is False:
        return None
    if value is True:
        return curiosity_net.Curiosity()
    if isinstance(value, curiosity_net.Curiosity):
        return value
    if isinstance(value, dict):
        try:
            return curiosity_net.Curiosity(**value)
        except TypeError as e:
            raise ValueError(f"bad curiosity option: {e}") from None
    raise ValueError(f"curiosity must be a Curiosity, a dict of its options, True or None, got {value!r}")


def configure(model, **hyper: Any) -> tuple[CAMEOConfig, Any, dict]:
    """(config, prior, record) of CAMEO on ``model``: the model's defaults overridden by
    ``hyper``, validated (the hyperparameters are ``cameo``'s)."""
    hyper.setdefault("evaluation", "rollout")
    # The model's default applies to "rollout"; bootstrap and td always refresh the current point.
    hyper.setdefault("refresh_current", model.defaults.get("refresh_current", True)
                     if hyper["evaluation"] == "rollout" else True)
    hyper.setdefault("curiosity", model.defaults.get("curiosity", curiosity_net.Curiosity()))
    hyper.setdefault("ess_threshold", 0.5)
    hyper.setdefault("self_normalised", True)
    curiosity_given = hyper["curiosity"]
    hyper["curiosity"] = _curiosity_config(curiosity_given)
    h = resolve(model, {k: v for k, v in hyper.items() if k != "curiosity"},
                tuple(k for k in CAMEO_HYPERPARAMETERS if k != "curiosity"), "cameo")
    h["curiosity"] = hyper["curiosity"]
    h["mu"] = hp.unit_interval("mu", h["mu"])
    h.setdefault("curiosity_weight", None)
    if h["curiosity_weight"] is None:
        weight = 1.0 - h["mu"]
    else:
        weight = float(h["curiosity_weight"])
        if not (weight >= 0 and weight < float("inf")):
            raise ValueError(f"curiosity_weight must be a finite number >= 0 or None, got {h['curiosity_weight']!r}")
    if h["evaluation"] not in EVALUATIONS:
        raise ValueError(f"evaluation must be one of {EVALUATIONS}, got {h['evaluation']!r}")
    if h["evaluation"] != "rollout" and not h["refresh_current"]:
        raise ValueError(
            "refresh_current=False needs evaluation='rollout': bootstrap and td score the "
            "proposal on the current point's fresh episodes every step")
    if h.get("freeze_after") is not None:
        fa = h["freeze_after"]
        if isinstance(fa, bool) or not isinstance(fa, int) or fa < 0:
            raise ValueError(f"freeze_after must be an integer >= 0 or None, got {fa!r}")
    if not 0.0 < float(h["ess_threshold"]) <= 1.0:
        raise ValueError(f"ess_threshold must be in (0, 1], got {h['ess_threshold']!r}")
    prior = h.pop("prior", None) or model.prior
    as_log_prior(prior)  # validated here, not inside a trace
    config = CAMEOConfig(
        env=model.env, policy=model.policy, sigma=check_sigma(h["sigma"]),
        temperature=h["temperature"], num_episodes=h["num_episodes"], gamma=h["gamma"],
        mu=h["mu"], curiosity_weight=weight, refresh_current=bool(h["refresh_current"]), evaluation=h["evaluation"],
        curiosity=h["curiosity"], freeze_after=h.get("freeze_after"),
        ess_threshold=float(h["ess_threshold"]), self_normalised=bool(h["self_normalised"]),
    )
    record = {**h, "prior": prior if isinstance(prior, str) else repr(prior),
              "curiosity": None if h["curiosity"] is None else dict(h["curiosity"].__dict__)}
    return config, prior, record


def cameo(model, **hyper: Any) -> ModelSamplingAlgorithm:
    """CAMEO (Algorithm 2) as a ``SamplingAlgorithm`` over flat theta.

    Hyperparameters (defaults from ``model.defaults``): ``sigma`` (sigma_p), ``mu`` in
    [0, 1], ``temperature`` T > 0, ``num_episodes`` N, ``gamma``; ``curiosity``
    (a ``Curiosity``, a dict of its options, or None for no curiosity network);
    ``curiosity_weight`` lambda in R = mu G + lambda L (None: 1 - mu, the paper's Eq. 5);
    ``evaluation`` in ``("rollout", "bootstrap", "td")``; ``refresh_current`` (default:
    the model's, else True, the paper; bootstrap/td always refresh; only ``"rollout"`` can
    keep stored episodes); ``freeze_after`` (None:
    Phi always learns); ``ess_threshold`` (fraction of N below which bootstrap/td fall back
    to fresh episodes, default 0.5); ``self_normalised`` IS weights (default True);
    ``prior`` (default: the model's). The default preset's grids run mu = 1,
    ``curiosity_weight=1`` on the standardised L, exact; ``models.get(name, preset="paper")``
    gives the paper's mu = 0.5 mixing on the box prior.
    """
    config, prior, record = configure(model, **hyper)
    log_prior = as_log_prior(prior)
    kernel = build_kernel(config)

    def init_fn(position: Array, rng_key: Array) -> CAMEOState:
        model.policy.check_theta(position)
        return init(config, position, rng_key, log_prior)

    def step_fn(rng_key: Array, state: CAMEOState):
        return kernel(rng_key, state, log_prior)

    return with_model(SamplingAlgorithm(init_fn, step_fn), model, "cameo", record)
