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

The code follows those steps: ``build_kernel``'s ``kernel`` is Algorithm 2 in a few lines
(propose, ``evaluate``, ``acceptance.metropolis_hastings``, ``train_curiosity``), and the
evaluation strategies (``EVALUATION_STRATEGIES``: ``fresh_rollouts``, ``importance_sampled``)
share one signature, ``(config, keys, theta, theta', stored episodes, Phi, T) -> StepEvaluation``.
``fresh_rollouts`` simulates theta and theta' in one batched rollout and scores the 2N
episodes in one Phi pass. Work that cannot change the chain is not done: with lambda = 0 no
Phi exists; once frozen, Phi's training is skipped (not masked) when no chain trains;
episodes are carried in the state only where the kernel reuses them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
from blackjax.base import SamplingAlgorithm
from blackjax.mcmc.random_walk import normal as normal_step

from ..envs.base import Array, Environment
from ..episodes import curiosity as curiosity_net
from ..episodes.policy import Policy
from ..episodes.rollout import Trajectories, rollout
from ..keys import as_key, stream
from .acceptance import metropolis_hastings
from .base import EpisodeMeans
from .hyperparameters import CURIOSITY, ENGINE, REFRESH, SHARED
from .cameo_step import EVALUATION_STRATEGIES, StepEvaluation, accepted_trajectories, train_curiosity

__all__ = ["CAMEOConfig", "CAMEOInfo", "CAMEOState", "CAMEO_HYPERPARAMETERS", "EVALUATIONS", "as_top_level_api",
           "build_kernel", "init"]

EVALUATIONS = ("rollout", "bootstrap", "td")
PAPER_OWN = ("mu", "evaluation", "freeze_after", "ess_threshold", "self_normalised")  # the paper's Phi's alone
CAMEO_HYPERPARAMETERS = SHARED + PAPER_OWN[:1] + REFRESH + PAPER_OWN[1:] + CURIOSITY + ENGINE


class CAMEOState(NamedTuple):
    """One CAMEO chain.

    Attributes
    ----------
    position : Array
        theta, [D].
    log_prior : Array
        log p(theta).
    trajectories : Trajectories or None
        The current point's N episodes where the kernel reuses them (``refresh_current=False``;
        tempering's swaps); None otherwise (no dead state).
    curiosity : CuriosityState or None
        Phi (None when lambda = 0 or no network).
    step : Array
        int32, MH steps taken (the clock of ``freeze_after``).
    """

    position: Array
    log_prior: Array
    trajectories: Trajectories | None
    curiosity: curiosity_net.CuriosityState | None
    step: Array


class CAMEOInfo(NamedTuple):
    """One CAMEO step of one chain: ``KernelInfo``'s fields first (the log-estimates are log U with
    the current Phi), then CAMEO's own.

    Attributes
    ----------
    acceptance_rate, is_accepted, is_nonfinite, env_steps, current_log_estimate,
    proposal_log_estimate, current_log_prior, proposal_log_prior
        ``KernelInfo``'s, in its order (``kernels.info``; tests/kernels/test_specs.py checks it).
    current_aux : EpisodeMeans
        The current point's episodes.
    proposal_aux : EpisodeMeans
        The proposal's episodes.
    bootstrap_ess : Array
        ESS of the IS weights (NaN under "rollout").
    used_fallback : Array
        bootstrap/td fell back to fresh episodes.
    curiosity_loss : Array
        Phi's training loss (NaN if not trained).
    curiosity_nonfinite : Array
        A non-finite Phi update was skipped.
    curiosity_trained : Array
        Phi was trained this step.
    curiosity_reset : Array
        L was non-finite or beyond ``max_error``: scored without L, Phi reset.
    """

    acceptance_rate: Array
    is_accepted: Array
    is_nonfinite: Array
    env_steps: Array
    current_log_estimate: Array
    proposal_log_estimate: Array
    current_log_prior: Array
    proposal_log_prior: Array
    current_aux: EpisodeMeans
    proposal_aux: EpisodeMeans
    bootstrap_ess: Array
    used_fallback: Array
    curiosity_loss: Array
    curiosity_nonfinite: Array
    curiosity_trained: Array
    curiosity_reset: Array


@dataclass(frozen=True)
class CAMEOConfig:
    """What ``build_kernel`` closes over, validated by ``configure``.

    Attributes
    ----------
    env : Environment
    policy : Policy
    sigma, temperature, num_episodes, gamma, mu, refresh_current, evaluation, freeze_after,
    ess_threshold, self_normalised
        ``paper_cameo``'s hyperparameters (its Parameters).
    curiosity_weight : float
        lambda in R = mu G + lambda L (1 - mu: the paper's).
    curiosity : Curiosity or None
        Phi's configuration; None when lambda = 0 (Phi could not matter).
    store_trajectories : bool
        Keep the accepted episodes even when refreshing (tempering's swaps need them).
    """

    env: Environment
    policy: Policy
    sigma: Any
    temperature: float
    num_episodes: int
    gamma: float
    mu: float
    curiosity_weight: float  # lambda in R = mu G + lambda L (1 - mu: the paper's)
    refresh_current: bool
    evaluation: str
    curiosity: curiosity_net.Curiosity | None  # None when lambda = 0: Phi could not matter
    freeze_after: int | None
    ess_threshold: float
    self_normalised: bool
    store_trajectories: bool = False  # keep the accepted episodes even when refreshing

    @property
    def keeps_trajectories(self) -> bool:
        return (not self.refresh_current) or self.store_trajectories


def init(config: CAMEOConfig, position: Array, rng_key: Array, logprior_fn) -> CAMEOState:
    """A chain at ``position``: a fresh Phi, and N episodes where the kernel keeps episodes.

    Parameters
    ----------
    config : CAMEOConfig
        The kernel's configuration.
    position : Array
        theta, [D].
    rng_key : Array
        Key of the first episodes and of Phi's initial weights.
    logprior_fn : callable
        ``logprior_fn(theta) -> log p(theta)``.

    Returns
    -------
    CAMEOState
    """
    k_roll, k_phi = jax.random.split(as_key(rng_key))
    traj = None
    if config.keeps_trajectories:
        traj = rollout(config.env, config.policy, position, k_roll, config.num_episodes)
    phi = None
    if config.curiosity is not None:
        phi = curiosity_net.init(config.curiosity, k_phi, config.env.obs_size, config.env.action_width)
    return CAMEOState(position, jnp.asarray(logprior_fn(position), jnp.float32), traj, phi, jnp.int32(0))


# --- the kernel ------------------------------------------------------------------------------


def _info(ev: StepEvaluation, accepted, p_accept, nonfinite, log_prior, new_log_prior, loss, phi_bad,
          trained) -> CAMEOInfo:
    cur, prop = ev.current, ev.proposal
    means = lambda e: EpisodeMeans(e.mean_return, e.curiosity_error, e.mean_length)  # noqa: E731
    return CAMEOInfo(
        acceptance_rate=p_accept, is_accepted=accepted, is_nonfinite=nonfinite,
        env_steps=ev.env_steps.astype(jnp.int32),
        current_log_estimate=cur.log_utility, proposal_log_estimate=prop.log_utility,
        current_log_prior=log_prior, proposal_log_prior=new_log_prior,
        current_aux=means(cur), proposal_aux=means(prop),
        bootstrap_ess=ev.bootstrap_ess, used_fallback=ev.used_fallback,
        curiosity_loss=loss, curiosity_nonfinite=phi_bad, curiosity_trained=trained,
        curiosity_reset=ev.curiosity_reset,
    )


def build_kernel(config: CAMEOConfig) -> Callable:
    """Algorithm 2's transition.

    Parameters
    ----------
    config : CAMEOConfig
        The kernel's configuration.

    Returns
    -------
    callable
        ``kernel(rng_key, state, logprior_fn, inverse_temperature=1.0, scale=1.0) -> (CAMEOState,
        CAMEOInfo)``. ``inverse_temperature`` beta tempers the utility: U = exp(beta R / T) (the
        temperature T / beta), what a parallel-tempering level runs (``cameo_mcmc.tempering``);
        beta = 1 is the kernel above, bit for bit. ``scale`` multiplies sigma_p (a tempering
        level's own scale).
    """
    evaluate = EVALUATION_STRATEGIES[config.evaluation]

    def kernel(rng_key: Array, state: CAMEOState, logprior_fn,
               inverse_temperature: Array | float = 1.0, scale: Array | float = 1.0) -> tuple[CAMEOState, CAMEOInfo]:
        """Algorithm 2: propose, evaluate both points, accept, train Phi."""
        rng_key = as_key(rng_key)
        key_proposal, key_accept = jax.random.split(rng_key, 2)
        keys_estimate = tuple(jax.random.split(stream(rng_key, "estimate"), 2))  # as pseudo_marginal
        temperature = config.temperature / inverse_temperature
        theta = state.position

        new_theta = theta + normal_step(config.sigma * scale)(key_proposal, theta)
        new_log_prior = jnp.asarray(logprior_fn(new_theta), jnp.float32)
        stored = None if config.refresh_current else state.trajectories
        ev = evaluate(config, keys_estimate, theta, new_theta, stored, state.curiosity, temperature)
        (position, log_prior), accepted, p_accept, nonfinite = metropolis_hastings(
            key_accept, ev.proposal.log_utility, new_log_prior, ev.current.log_utility,
            state.log_prior, (theta, state.log_prior), (new_theta, new_log_prior))
        phi, loss, phi_bad, trained = state.curiosity, jnp.float32(jnp.nan), jnp.bool_(False), jnp.bool_(False)
        if phi is not None:
            phi, loss, phi_bad, trained = train_curiosity(config, rng_key, phi, state.step, ev, accepted)

        kept = accepted_trajectories(ev, accepted) if config.keeps_trajectories else None
        new_state = CAMEOState(position, log_prior, kept, phi, state.step + 1)
        info = _info(ev, accepted, p_accept, nonfinite, state.log_prior, new_log_prior, loss, phi_bad, trained)
        return new_state, info

    return kernel


def as_top_level_api(config: CAMEOConfig, logprior_fn: Callable[[Array], Array]) -> SamplingAlgorithm:
    """The paper's Algorithm 2 for any environment and policy and any prior: the plain pair.

    Parameters
    ----------
    config : CAMEOConfig
        The env, the policy, its curiosity network and evaluation included.
    logprior_fn : callable
        ``logprior_fn(theta) -> log p(theta)``.

    Returns
    -------
    SamplingAlgorithm
        ``init(position, rng_key)`` and ``step(rng_key, state)``; no model needed.
    """
    kernel = build_kernel(config)

    def init_fn(position: Array, rng_key: Array) -> CAMEOState:
        config.policy.check_theta(position)
        return init(config, position, rng_key, logprior_fn)

    def step_fn(rng_key: Array, state: CAMEOState):
        return kernel(rng_key, state, logprior_fn)

    return SamplingAlgorithm(init_fn, step_fn)
