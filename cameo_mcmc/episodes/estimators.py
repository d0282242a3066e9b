"""Pseudo-marginal estimates of the RL target's likelihood term (paper Sec. III, Eq. 4).

eta_T(theta) = E_{tau ~ pi_theta}[exp(R(tau) / T)] is estimated without bias by the mean of
exp(R_i / T) over N episodes; we always work with its logarithm,
log U_N = logsumexp_i(R_i / T) - log N, which stays finite for returns like 500 at T = 0.01
(exp(50000) overflows, the log-sum-exp does not).

``utility="exp-mean"`` is a second estimator, of a second target: U_N = exp((1/N) sum_i G_i / T),
the exponential of the N episodes' mean return. It is an unbiased estimate of
eta_N(theta) = E[exp(mean_i G_i / T)] = (E[exp(G / (N T))])^N (the episodes are independent), so
an exact pseudo-marginal chain on it targets p(theta) eta_N(theta): N copies of the paper's
target at temperature N T, far less risk-seeking, and exp(E[G] / T) (risk-neutral) as N grows.
Its log-estimate follows the mean return rather than the best episode (docs/design.md §1).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.special import ndtr

from ..envs.base import Array, Environment
from .policy import MLPPolicy
from .engines import episodes
from .pool import EpisodeResults
from .rollout import Trajectories, rollout


def log_mean_exp(terms: Array) -> Array:
    """log((1/N) sum_i exp(terms_i)) over the last axis, in log space."""
    n = terms.shape[-1]
    return jax.nn.logsumexp(terms, axis=-1) - jnp.log(jnp.float32(n))


def log_mean_exp_utility(values: Array, temperature: float | Array) -> Array:
    """log U_N = log((1/N) sum_i exp(values_i / T)), over the last axis, in log space (eq. 3).

    Parameters
    ----------
    values : Array
        ``[..., N]`` returns G_i.
    temperature : float or Array
        T.

    Returns
    -------
    Array
        ``[...]``.
    """
    return log_mean_exp(values / temperature)


UTILITIES = ("mean-exp", "exp-mean")  # the paper's mean of exp(G_i / T); exp of the mean return / T


def log_utility(values: Array, temperature: float | Array, utility: str = "mean-exp") -> Array:
    """log U_N of ``values [..., N]``: ``"mean-exp"`` log((1/N) sum_i exp(G_i / T)) (the
    paper's), ``"exp-mean"`` (1/N) sum_i G_i / T (module docstring)."""
    if utility == "exp-mean":
        return jnp.mean(values / temperature, axis=-1)
    return log_mean_exp_utility(values, temperature)


def likelihood_ratio_gradient(policy: MLPPolicy, theta: Array, trajectories: Trajectories, values: Array,
                              temperature: float | Array, utility: str = "mean-exp") -> Array:
    """The likelihood-ratio estimate of grad log eta(theta) from the episodes of one estimate
    (docs/design.md §8): with S_i = sum_t grad log pi_theta(a_t | s_t) the score of episode i,

    - ``"mean-exp"``: sum_i (w_i - 1/N) S_i, w = softmax(G / T) (grad log E[exp(G / T)] =
      E[exp(G / T) S] / E[exp(G / T)]; the 1/N term is a control variate, E[S] = 0);
    - ``"exp-mean"``: N sum_i (w_i - 1/N) S_i, w = softmax(G / (N T)) (log eta_N = N log
      E[exp(G / (N T))]).

    ``values [N]`` are the G_i the estimate used; one backward pass over the stored steps."""
    n = values.shape[-1]
    if utility == "exp-mean":
        coef = n * (jax.nn.softmax(values / (n * temperature)) - 1.0 / n)
    else:
        coef = jax.nn.softmax(values / temperature) - 1.0 / n
    coef = jax.lax.stop_gradient(coef)

    # sum_i c_i sum_t log pi(a_t | s_t) over the steps that happened (the policy's own form)
    weights = coef[:, None] * trajectories.mask

    def weighted_log_likelihood(th):
        return policy.log_likelihood(th, trajectories.obs, trajectories.actions, weights)

    return jax.grad(weighted_log_likelihood)(theta)


class EpisodeSummary(NamedTuple):
    """Per-evaluation scalars kept along the chain (no trajectories: memory is C*K*D).

    Attributes
    ----------
    mean_return : Array
        The episodes' mean undiscounted return, the task's score.
    mean_discounted_return : Array
        Their mean G = sum gamma^t r_t, what the target uses.
    mean_length : Array
        Their mean length in steps.
    env_steps : Array
        int32: the env steps simulated for this estimate.
    """

    mean_return: Array  # undiscounted, the task's score
    mean_discounted_return: Array  # G = sum gamma^t r_t, what the target uses
    mean_length: Array
    env_steps: Array  # int32, steps simulated for this estimate


def summarize(trajectories: Trajectories, gamma: float) -> EpisodeSummary:
    return EpisodeSummary(
        mean_return=jnp.mean(trajectories.returns(1.0)),
        mean_discounted_return=jnp.mean(trajectories.returns(gamma)),
        mean_length=jnp.mean(trajectories.lengths.astype(jnp.float32)),
        env_steps=jnp.sum(trajectories.lengths).astype(jnp.int32),
    )


class UtilityEstimator(NamedTuple):
    """N fresh episodes of pi_theta -> log U_N(theta) = logsumexp(G_i / T) - log N (Alg. 1),
    or with ``utility="exp-mean"`` the mean of G_i / T (``log_utility``).

    Attributes
    ----------
    env : Environment
    policy : Policy
    num_episodes : int
        N.
    temperature : float
        T of U = exp(G / T).
    gamma : float
        The discount of G.
    utility : str
        ``"mean-exp"`` (the paper's, an unbiased estimate of E[exp(G / T)]) or ``"exp-mean"``.
    common_resets : bool
        The correlated kernel's noise drives the resets too.
    engine : str
        The episode engine of ``summary_estimate`` (``episodes.engines``: ``"lockstep"``,
        ``"pool"`` or ``"pool:S"``, resolved): the same episodes whichever runs them.
    """

    env: Environment
    policy: MLPPolicy
    num_episodes: int
    temperature: float
    gamma: float
    utility: str = "mean-exp"
    common_resets: bool = False  # the correlated kernel's noise drives the resets too
    engine: str = "lockstep"  # summary_estimate's episode engine (episodes.engines), resolved

    def estimate(self, rng_key: Array, theta: Array, action_uniforms: Array | None = None,
                 reset_uniforms: Array | None = None) -> tuple[Array, Trajectories]:
        """The log-estimate and the episodes it came from (for curiosity or the bootstrap);
        ``action_uniforms`` and ``reset_uniforms`` as in ``rollout`` (the correlated kernel's
        common random numbers)."""
        traj = rollout(self.env, self.policy, theta, rng_key, self.num_episodes,
                       action_uniforms=action_uniforms, reset_uniforms=reset_uniforms)
        return log_utility(traj.returns(self.gamma), self.temperature, self.utility), traj

    def log_terms(self, rng_key: Array, theta: Array) -> tuple[Array, EpisodeSummary]:
        """The per-episode log-utilities G_i / T ``[N]`` (log U_N is their log-mean-exp) and
        the episodes' summary: what a tempered level (``cameo_mcmc.tempering``) stores."""
        if self.utility != "mean-exp":
            raise ValueError("tempered levels use the paper's utility (mean-exp) only")
        traj = episodes(self.engine, self.env, self.policy, theta, rng_key, self.num_episodes)
        return traj.returns(self.gamma) / self.temperature, summarize(traj, self.gamma)

    def summary_estimate(self, rng_key: Array, theta: Array, action_uniforms: Array | None = None,
                         reset_uniforms: Array | None = None) -> tuple[Array, EpisodeSummary]:
        """The log-estimate and its episodes' summary, from the estimator's ``engine``
        (``episodes.engines``: the same episodes from either; under vmap a pool runs every
        chain's in one pool, and keeps no trajectories)."""
        return self.from_episodes(episodes(self.engine, self.env, self.policy, theta, rng_key, self.num_episodes,
                                           action_uniforms=action_uniforms, reset_uniforms=reset_uniforms))

    def from_episodes(self, episodes: Trajectories | EpisodeResults) -> tuple[Array, EpisodeSummary]:
        """log U_N and the summary of N finished episodes (``Trajectories`` or the pool's
        ``EpisodeResults``): what ``summary_estimate`` returns for them."""
        return log_utility(episodes.returns(self.gamma), self.temperature, self.utility), summarize(episodes, self.gamma)

    def __call__(self, rng_key: Array, theta: Array) -> tuple[Array, EpisodeSummary]:
        """``log_estimate_fn`` for ``pseudo_marginal(..., has_aux=True)``."""
        return self.summary_estimate(rng_key, theta)

    def with_gradient(self, rng_key: Array, theta: Array, action_uniforms: Array | None = None,
                      reset_uniforms: Array | None = None) -> tuple[Array, Array, EpisodeSummary]:
        """``estimate_fn`` for the Langevin kernel: log U_N, its likelihood-ratio gradient from
        the same episodes (``likelihood_ratio_gradient``) and their summary."""
        log_u, traj = self.estimate(rng_key, theta, action_uniforms, reset_uniforms)
        grad = likelihood_ratio_gradient(self.policy, theta, traj, traj.returns(self.gamma), self.temperature,
                                         self.utility)
        return log_u, grad, summarize(traj, self.gamma)

    def correlated_with_gradient(self, rng_key: Array, theta: Array,
                                 noise: Array) -> tuple[Array, Array, EpisodeSummary]:
        """``with_gradient`` under common random numbers (as ``correlated``)."""
        return self.with_gradient(rng_key, theta, *self.uniforms(noise))

    @property
    def noise_shape(self) -> tuple[int, int]:
        """The correlated kernel's auxiliary noise: one N(0, 1) per episode, time step and
        component of the policy's ``noise_shape`` (time-major), and with ``common_resets`` one
        per reset uniform (``env.reset_uniforms``) after them."""
        extra = self.env.reset_uniforms if self.common_resets else 0
        return (self.num_episodes, self.env.max_steps * self._per_step + extra)

    @property
    def _per_step(self) -> int:
        return math.prod(self.policy.noise_shape)

    def uniforms(self, noise: Array) -> tuple[Array, Array | None]:
        """The (action, reset) uniforms Phi(noise) of the correlated kernel's noise (reset: None
        without ``common_resets``). A Gaussian policy's actions take z = Phi^{-1}(Phi(noise)):
        the noise itself is their standard normals."""
        h = self.env.max_steps * self._per_step
        u = ndtr(noise)
        actions = u[:, :h].reshape(u.shape[0], self.env.max_steps, *self.policy.noise_shape)
        return actions, (u[:, h:] if self.common_resets else None)

    def correlated(self, rng_key: Array, theta: Array, noise: Array) -> tuple[Array, EpisodeSummary]:
        """``log_estimate_fn`` for the correlated kernel (``pseudo_marginal(..., correlation=)``):
        the action uniforms are Phi(noise) (common random numbers for theta and theta'); the
        resets too with ``common_resets``, else they draw from ``rng_key`` as the env steps do,
        fresh each step (cartpole's and acrobot's steps, and the grids' resets and steps, are
        deterministic: with ``common_resets`` the noise is all the estimator's randomness)."""
        return self.summary_estimate(rng_key, theta, *self.uniforms(noise))
