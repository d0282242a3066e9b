"""CAMEO with a novelty estimator shared by the chains, annealed off before the retained draws
(docs/design.md §4).

Each chain is a random-walk pseudo-marginal chain over theta whose auxiliary variable is the
current point's N episodes (its log U_N is a function of them). At step k every chain

1. proposes theta' = theta + sigma N(0, I) and runs N fresh episodes of theta' (with
   ``refresh_current=True`` fresh episodes of theta too: MCwM with curiosity, the paper's
   Algorithm 2);
2. scores both points with the novelty estimator of this step: B(theta's episodes),
   B(theta''s episodes) (``episodes.novelty``: counts, rnd or the paper's forward Phi);
3. accepts with probability min(1, exp(l(theta') - l(theta))), where
   l = log p(theta) + log U_N + w_k B and w_k the ``CuriositySchedule``'s weight;

then the estimator is updated from every chain's current episodes (``shared=True``: one
estimator, gathered over devices with ``all_gather``, so the chains push each other apart) or
each chain's own (``shared=False``). While w_k > 0 the target moves with the estimator:
adaptive MCMC, the exploration phase. Once w_k = 0 (step ``explore_steps`` on) the estimator
is no longer scored or updated and l is log p + the stored log U_N: the exact
pseudo-marginal chain of p(theta) E[exp(G / T)] (``refresh_current=False``), whose draws the
diagnostics describe.

The step moves all chains at once (a population kernel, like ``differential_evolution``): the
shared estimator is held by every chain as the same copy (initialised from ``novelty_seed``,
updated with its own key stream), so checkpoints, resume and sharding see ordinary per-chain
states, and the draws on one and two devices are equal.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
from blackjax.mcmc.random_walk import normal as normal_step

from ..envs.base import Array, Environment
from ..episodes import novelty as nv
from ..episodes.estimators import log_utility
from ..episodes.policy import Policy
from ..episodes.rollout import Trajectories, rollout
from ..keys import as_key, stream
from .acceptance import metropolis_hastings
from .base import (EpisodeMeans, PopulationAlgorithm, check_population_batch,
                   shared_state_algorithm)
from .pseudo_marginal import check_initial_estimate
from .schedule import CuriositySchedule

__all__ = ["NoveltyCAMEOConfig", "NoveltyCAMEOInfo", "NoveltyCAMEOState", "as_top_level_api", "build_kernel",
           "end_exploration", "init"]


class NoveltyCAMEOState(NamedTuple):
    """One chain of the shared-novelty CAMEO.

    Attributes
    ----------
    position : Array
        theta, [D].
    log_estimate : Array
        log U_N of the stored episodes (the task's term, without curiosity).
    log_prior : Array
        log p(theta).
    means : tuple of Array
        (mean undiscounted return, mean length) of the point's N episodes.
    summary : pytree
        The estimator's summary of the point's N episodes: the part of the auxiliary variable
        the target needs beside log U_N (``episodes.novelty``).
    novelty : pytree
        The estimator's state (the same copy on every chain when shared).
    novelty_key : Array
        The estimator's update key as raw threefry key data (what a checkpoint can hold; the
        same on every chain when shared).
    step : Array
        int32, MH steps taken (the schedule's clock).
    """

    position: Array
    log_estimate: Array
    log_prior: Array
    means: tuple
    summary: Any
    novelty: Any
    novelty_key: Array
    step: Array


class NoveltyCAMEOInfo(NamedTuple):
    """One step of one chain: ``KernelInfo``'s fields first (the log-estimates are the tilted ones
    the test used, log U_N + w B; log U_N once w = 0), then the kernel's own.

    Attributes
    ----------
    acceptance_rate, is_accepted, is_nonfinite, env_steps, current_log_estimate,
    proposal_log_estimate, current_log_prior, proposal_log_prior
        ``KernelInfo``'s, in its order (``kernels.info``; tests/kernels/test_specs.py checks it).
    current_aux : EpisodeMeans
        The current point's episodes; ``curiosity_error`` is its bonus B (0 once w = 0).
    proposal_aux : EpisodeMeans
        The proposal's, likewise.
    curiosity_weight : Array
        w_k this step.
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
    curiosity_weight: Array


@dataclass(frozen=True)
class NoveltyCAMEOConfig:
    """What ``build_kernel`` closes over, validated by ``configure``.

    Attributes
    ----------
    env : Environment
    policy : Policy
    sigma, temperature, num_episodes, gamma, utility, shared, refresh_current, novelty_seed
        ``novelty_cameo``'s hyperparameters.
    estimator : Novelty
        The novelty estimator (``episodes.novelty``).
    schedule : CuriositySchedule
        w_k along the chain.
    """

    env: Environment
    policy: Policy
    sigma: Any
    temperature: float
    num_episodes: int
    gamma: float
    utility: str
    estimator: nv.Novelty
    schedule: CuriositySchedule
    shared: bool
    refresh_current: bool
    novelty_seed: int


def _means(traj: Trajectories) -> tuple[Array, Array]:
    """(mean undiscounted return, mean length) of the episodes."""
    return jnp.mean(traj.returns(1.0)), jnp.mean(traj.lengths.astype(jnp.float32))


def init(config: NoveltyCAMEOConfig, position: Array, rng_key: Array, logprior_fn) -> NoveltyCAMEOState:
    """A chain at ``position``: N episodes there, the estimator from ``novelty_seed`` (shared) or
    the chain's key.

    Parameters
    ----------
    config : NoveltyCAMEOConfig
        The kernel's configuration.
    position : Array
        theta, [D].
    rng_key : Array
        Key of the first episodes (and of a per-chain estimator).
    logprior_fn : callable
        ``logprior_fn(theta) -> log p(theta)``.

    Returns
    -------
    NoveltyCAMEOState
        One chain's state; ``sample`` stacks them over chains.
    """
    rng_key = as_key(rng_key)
    traj = rollout(config.env, config.policy, position, rng_key, config.num_episodes)
    log_u = log_utility(traj.returns(config.gamma), config.temperature, config.utility)
    log_prior = jnp.asarray(logprior_fn(position), jnp.float32)
    check_initial_estimate(log_u, log_prior)
    if config.shared:
        base = jax.random.key(config.novelty_seed)
    else:  # a threefry key from the chain's own stream, whatever the chain key's implementation
        base = jax.random.wrap_key_data(jax.random.bits(stream(rng_key, "novelty"), (2,), jnp.uint32))
    estimator_state = config.estimator.init(base)
    return NoveltyCAMEOState(position, log_u, log_prior, _means(traj), config.estimator.summary(estimator_state, traj),
                             estimator_state, jax.random.key_data(stream(base, "updates")), jnp.int32(0))


def _propose(config: NoveltyCAMEOConfig, logprior_fn, key: Array, state: NoveltyCAMEOState):
    """theta', its prior, log U_N and episodes of N fresh episodes, and the current point's
    (refreshed episodes, or None: the stored ones)."""
    key = as_key(key)
    key_proposal, key_accept = jax.random.split(key)
    key_estimate, key_refresh = jax.random.split(stream(key, "estimate"), 2)
    env, policy, N = config.env, config.policy, config.num_episodes
    new_theta = state.position + normal_step(config.sigma)(key_proposal, state.position)
    if config.refresh_current:
        both = jax.vmap(lambda th, k: rollout(env, policy, th, k, N))(
            jnp.stack([new_theta, state.position]), jnp.stack([key_estimate, key_refresh]))
        fresh, refreshed = (jax.tree.map(lambda x, i=i: x[i], both) for i in (0, 1))
        steps = jnp.sum(both.lengths)
        log_u_cur = log_utility(refreshed.returns(config.gamma), config.temperature, config.utility)
        cur_means = _means(refreshed)
    else:
        fresh = rollout(env, policy, new_theta, key_estimate, N)
        refreshed, steps, log_u_cur, cur_means = None, jnp.sum(fresh.lengths), state.log_estimate, None
    log_u_new = log_utility(fresh.returns(config.gamma), config.temperature, config.utility)
    new_log_prior = jnp.asarray(logprior_fn(new_theta), jnp.float32)
    return (key_accept, new_theta, new_log_prior, fresh, log_u_new, _means(fresh), refreshed, log_u_cur,
            cur_means, steps)


def _summaries(config: NoveltyCAMEOConfig, w: Array, novelty, states: NoveltyCAMEOState, fresh, refreshed):
    """The estimator's summaries of the proposals' (and refreshed current points') episodes while
    w > 0; zeros once w = 0, when no later step scores or updates with them (the schedule never
    rises again), so the exact phase does not pay for them."""
    per_chain = None if config.shared else 0
    summarise = jax.vmap(config.estimator.summary, in_axes=(per_chain, 0))

    def compute():
        current = states.summary if refreshed is None else summarise(novelty, refreshed)
        return summarise(novelty, fresh), current

    def skip():
        shape = jax.eval_shape(compute)[0]
        zeros = jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), shape)
        return zeros, states.summary if refreshed is None else zeros

    return jax.lax.cond(w > 0, compute, skip)


def _scores(config: NoveltyCAMEOConfig, novelty, proposal, current) -> tuple[Array, Array]:
    """B of every chain's proposal and current point, in one pass over the 2C summaries."""
    both = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), proposal, current)
    if config.shared:
        b = jax.vmap(config.estimator.bonus, in_axes=(None, 0))(novelty, both)
    else:
        twice = jax.tree.map(lambda x: jnp.concatenate([x, x]), novelty)
        b = jax.vmap(config.estimator.bonus)(twice, both)
    c = b.shape[0] // 2
    return b[:c], b[c:]


def _first(tree):
    return jax.tree.map(lambda x: x[0], tree)


def _update(config: NoveltyCAMEOConfig, states: NoveltyCAMEOState, summaries, axis_name):
    """The estimator (and its key) after the step: from every chain's kept episodes, gathered
    over devices (shared), or each chain's from its own."""
    est = config.estimator
    if not config.shared:  # each chain's estimator from its own episodes
        keys = jax.vmap(jax.random.split)(jax.random.wrap_key_data(states.novelty_key))
        new = jax.vmap(lambda s, k, x: est.update(s, k, jax.tree.map(lambda a: a[None], x)))(
            states.novelty, keys[:, 1], summaries)
        return new, jax.random.key_data(keys[:, 0])
    gathered = summaries if axis_name is None else jax.tree.map(
        lambda x: jax.lax.all_gather(x, axis_name, tiled=True), summaries)
    key_next, key_use = jax.random.split(jax.random.wrap_key_data(_first(states.novelty_key)))
    new = est.update(_first(states.novelty), key_use, gathered)
    local = states.position.shape[0]
    spread = lambda x: jnp.broadcast_to(x, (local, *jnp.shape(x)))  # noqa: E731
    return jax.tree.map(spread, new), spread(jax.random.key_data(key_next))


def build_kernel(config: NoveltyCAMEOConfig) -> Callable:
    """The population transition (module docstring, steps 1-3 and the estimator's update).

    Parameters
    ----------
    config : NoveltyCAMEOConfig
        The kernel's configuration.

    Returns
    -------
    callable
        ``kernel(keys, states, logprior_fn, axis_name=None) -> (NoveltyCAMEOState,
        NoveltyCAMEOInfo)`` over all chains (leading axis [chain]); under ``shard_map``
        ``axis_name`` is the chain axis.
    """
    schedule = config.schedule

    def kernel(keys, states: NoveltyCAMEOState, logprior_fn, axis_name: str | None = None):
        step = states.step[0]  # every chain is at the same step
        w = schedule(step)
        novelty = _first(states.novelty) if config.shared else states.novelty
        (key_accept, new_theta, new_log_prior, fresh, log_u_new, new_means, refreshed, log_u_cur, cur_means,
         steps) = jax.vmap(lambda k, s: _propose(config, logprior_fn, k, s))(keys, states)
        proposal, current = _summaries(config, w, novelty, states, fresh, refreshed)
        cur_means = states.means if cur_means is None else cur_means
        zeros = jnp.zeros(keys.shape[0])
        b_new, b_cur = jax.lax.cond(w > 0, lambda: _scores(config, novelty, proposal, current), lambda: (zeros, zeros))
        l_new, l_cur = log_u_new + w * b_new, log_u_cur + w * b_cur
        (theta, log_u, log_prior, summary, means), accepted, p_accept, nonfinite = jax.vmap(
            metropolis_hastings)(key_accept, l_new, new_log_prior, l_cur, states.log_prior,
                                 (states.position, log_u_cur, states.log_prior, current, cur_means),
                                 (new_theta, log_u_new, new_log_prior, proposal, new_means))
        novelty_state, novelty_key = jax.lax.cond(
            schedule(step + 1) > 0, lambda: _update(config, states, summary, axis_name),
            lambda: (states.novelty, states.novelty_key))
        new_states = NoveltyCAMEOState(theta, log_u, log_prior, means, summary, novelty_state, novelty_key,
                                       states.step + 1)
        info = NoveltyCAMEOInfo(
            acceptance_rate=p_accept, is_accepted=accepted, is_nonfinite=nonfinite,
            env_steps=steps.astype(jnp.int32), current_log_estimate=l_cur, proposal_log_estimate=l_new,
            current_log_prior=states.log_prior, proposal_log_prior=new_log_prior,
            current_aux=EpisodeMeans(cur_means[0], b_cur, cur_means[1]),
            proposal_aux=EpisodeMeans(new_means[0], b_new, new_means[1]),
            curiosity_weight=jnp.broadcast_to(w, accepted.shape))
        return new_states, info

    return kernel


def end_exploration(states: NoveltyCAMEOState, explore_steps: int) -> NoveltyCAMEOState:
    """End the exploration now: the schedule's clock moved to ``explore_steps`` where it is behind.

    From the next step on w = 0, so the same compiled step continues as the exact chain: how
    an exploration measured in env steps (``sampling.phases``, ``sample_budget``) ends without
    a second program.

    Parameters
    ----------
    states : NoveltyCAMEOState
        The chains' states.
    explore_steps : int
        The schedule's ``explore_steps``.

    Returns
    -------
    NoveltyCAMEOState
        The same states, ``step`` at least ``explore_steps``.
    """
    return states._replace(step=jnp.maximum(states.step, jnp.int32(explore_steps)))


def as_top_level_api(config: NoveltyCAMEOConfig, logprior_fn: Callable[[Array], Array]) -> PopulationAlgorithm:
    """CAMEO with a novelty term for any environment, policy and estimator: the plain pair.

    Parameters
    ----------
    config : NoveltyCAMEOConfig
        The env, the policy, sigma, T, N, gamma, the utility, an ``episodes.novelty``
        estimator, a ``CuriositySchedule``, shared or per chain, refresh_current, novelty_seed.
    logprior_fn : callable
        ``logprior_fn(theta) -> log p(theta)``.

    Returns
    -------
    PopulationAlgorithm
        ``init(position, rng_key)`` per chain and ``step(keys[chain], states[chain],
        axis_name=None)`` over all chains; no model needed.
    """
    kernel = build_kernel(config)

    def init_fn(position: Array, rng_key: Array) -> NoveltyCAMEOState:
        config.policy.check_theta(position)
        return init(config, position, rng_key, logprior_fn)

    def step_fn(keys, states, axis_name=None):
        check_population_batch(keys, states, "cameo-novelty")
        return kernel(keys, states, logprior_fn, axis_name)

    return shared_state_algorithm(init_fn, step_fn)
