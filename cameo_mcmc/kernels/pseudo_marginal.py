"""Random-walk pseudo-marginal Metropolis-Hastings for any noisy likelihood estimator.

For a target pi(x) ∝ p(x) L(x) where only a noisy, non-negative, unbiased estimate L_hat(x)
is available, ``log_estimate_fn(rng_key, x) -> log L_hat(x)``:

- ``refresh_current=False`` is the exact pseudo-marginal kernel (Andrieu & Roberts 2009,
  "grouped independence MH"): the current point keeps the estimate it was accepted with, so
  the chain's invariant law has x-marginal exactly pi(x), whatever the noise.
- ``refresh_current=True`` is Monte-Carlo-within-Metropolis (MCwM, the paper's Algorithm 1):
  the current point is re-estimated every step. It is not exact: its stationary law depends
  on the noise and is wider than pi (with log-normal noise of log-sd 1 the variance of a
  N(0, 1) target comes out at 1.45, tests/kernels/test_pseudo_marginal.py), but it does not stick
  after a lucky over-estimate.

``correlation=rho`` is the correlated pseudo-marginal kernel (Deligiannidis, Doucet & Pitt
2018): the estimator's random numbers are an explicit auxiliary variable ``noise`` ~ N(0, I)
(shape ``noise_shape``), kept in the state, and the proposal moves it by Crank-Nicolson,
``noise' = rho * noise + sqrt(1 - rho^2) * eps``, a move reversible with respect to N(0, I),
so the chain targets p(x) L_hat(x, u) N(u; 0, I), whose x-marginal is pi(x) (exact, as the
uncorrelated kernel). The estimator is then ``log_estimate_fn(rng_key, x, noise)``: ``noise``
is the correlated part of its randomness (common random numbers for x and x'), ``rng_key``
any remaining, fresh each step. rho = 0 draws fresh noise: the uncorrelated kernel in law.

A NaN or infinite proposal estimate rejects the proposal and is counted in the info
(``is_nonfinite``). Proposals are ``x' = x + sigma * N(0, I)`` from BlackJAX's
``random_walk.normal`` (sigma a scalar, a vector of per-component scales, or a square
*scale* matrix S: the move is S z with z ~ N(0, I), so its covariance is S S^T, BlackJAX's
semantics; pass the Cholesky factor of the covariance you want). The MH test
(``acceptance.metropolis_hastings``, shared with CAMEO) uses BlackJAX's
``static_binomial_sampling`` and the same split of
``rng_key`` into (proposal, accept) keys as ``blackjax.additive_step_random_walk``; the
estimator keys come from an independent stream (``keys.stream(rng_key, "estimate")``), so
with a zero-variance estimator the chain is step for step the chain of
``blackjax.normal_random_walk``.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
from blackjax.base import SamplingAlgorithm
from blackjax.mcmc.random_walk import normal as normal_step

from ..envs.base import Array
from ..keys import as_key, stream
from .acceptance import metropolis_hastings
from .estimator_calls import call_estimator, check_initial_estimate, estimate_env_steps
from .hyperparameters import check_correlation, check_sigma

__all__ = ["Move", "PseudoMarginalInfo", "PseudoMarginalState", "accept", "as_top_level_api", "build_kernel",
           "call_estimator", "check_correlation", "check_initial_estimate", "check_sigma", "conclude",
           "estimate_env_steps", "init", "propose"]

ArrayTree = Any


class PseudoMarginalState(NamedTuple):
    """One pseudo-marginal chain.

    Attributes
    ----------
    position : pytree
        The point x.
    log_estimate : Array
        The stored log L_hat(x) (refreshed every step under MCwM).
    log_prior : Array
        log p(x) (0 without a prior).
    aux : pytree
        The estimator's auxiliary output at the point (``()`` without ``has_aux``).
    noise : Array or ()
        Correlated PM: the estimator's auxiliary N(0, I) variable at the point.
    """

    position: ArrayTree
    log_estimate: Array
    log_prior: Array
    aux: Any
    noise: Any = ()


class PseudoMarginalInfo(NamedTuple):
    """One pseudo-marginal step of one chain: ``KernelInfo``'s fields first (``env_steps``: the
    estimator calls' ``aux.env_steps`` where the aux has one, else 0), then the kernel's own.

    Attributes
    ----------
    acceptance_rate, is_accepted, is_nonfinite, env_steps, current_log_estimate,
    proposal_log_estimate, current_log_prior, proposal_log_prior
        ``KernelInfo``'s, in its order (``kernels.info``; tests/kernels/test_specs.py checks it).
    current_nonfinite : Array
        The current point's estimate, refreshed or stored, was not finite.
    current_aux : Any
        The aux of the current point's estimate the test used.
    proposal_aux : Any
        The aux of the proposal's.
    num_estimates : Array
        Estimator calls this step: 1 exact, 2 MCwM.
    """

    acceptance_rate: Array
    is_accepted: Array
    is_nonfinite: Array
    env_steps: Array
    current_log_estimate: Array
    proposal_log_estimate: Array
    current_log_prior: Array
    proposal_log_prior: Array
    current_nonfinite: Array
    current_aux: Any
    proposal_aux: Any
    num_estimates: Array


def init(
    position: ArrayTree,
    rng_key: Array,
    log_estimate_fn: Callable,
    logprior_fn: Callable | None = None,
    has_aux: bool = False,
    noise_shape: tuple[int, ...] | None = None,
) -> PseudoMarginalState:
    """A chain at ``position``: one estimator call there.

    Parameters
    ----------
    position : pytree
        The initial point.
    rng_key : Array
        Key of the first estimate (and of the noise).
    log_estimate_fn : callable
        The estimator (``as_top_level_api``).
    logprior_fn : callable, optional
        ``position -> log p(position)``; None is flat.
    has_aux : bool
        The estimator returns ``(log_estimate, aux)``.
    noise_shape : tuple of int, optional
        Correlated PM: the auxiliary noise's shape, drawn N(0, I) first.

    Returns
    -------
    PseudoMarginalState
        Refused in one line at a concrete init whose estimate or prior is not finite.
    """
    rng_key = as_key(rng_key)
    noise = None if noise_shape is None else jax.random.normal(stream(rng_key, "noise"), noise_shape)
    log_est, aux = call_estimator(log_estimate_fn, has_aux, rng_key, position, noise)
    log_prior = jnp.asarray(logprior_fn(position) if logprior_fn else 0.0, jnp.float32)
    check_initial_estimate(log_est, log_prior)
    return PseudoMarginalState(position, log_est, log_prior, aux, () if noise is None else noise)


def accept(key_accept: Array, current: PseudoMarginalState, proposed: PseudoMarginalState,
           refreshed: bool = False, log_hastings: Array = 0.0) -> tuple[Any, PseudoMarginalInfo]:
    """The shared MH test between two pseudo-marginal states, and the step's info.

    Every pseudo-marginal move (random walk, MCwM, differential evolution, Langevin) ends here.

    Parameters
    ----------
    key_accept : Array
        The test's key.
    current, proposed : PseudoMarginalState
        Or any NamedTuple with its fields.
    refreshed : bool
        The current point was re-estimated this step (MCwM): its episodes are counted too.
    log_hastings : Array
        log q(current | proposed) - log q(proposed | current) for an asymmetric proposal (the
        Langevin kernel's); 0 for a symmetric one.

    Returns
    -------
    tuple
        ``(state, PseudoMarginalInfo)``: the accepted state (``proposed`` or ``current``).
    """
    new_state, accepted, p_accept, nonfinite = metropolis_hastings(
        key_accept, proposed.log_estimate, proposed.log_prior, current.log_estimate, current.log_prior,
        current, proposed, log_hastings)
    info = PseudoMarginalInfo(
        acceptance_rate=p_accept,
        is_accepted=accepted,
        is_nonfinite=nonfinite,
        env_steps=estimate_env_steps(proposed.aux) + (estimate_env_steps(current.aux) if refreshed else 0),
        current_log_estimate=current.log_estimate,
        proposal_log_estimate=proposed.log_estimate,
        current_log_prior=current.log_prior,
        proposal_log_prior=proposed.log_prior,
        current_nonfinite=~jnp.isfinite(current.log_estimate) | ~jnp.isfinite(current.log_prior),
        current_aux=current.aux,
        proposal_aux=proposed.aux,
        num_estimates=jnp.int32(2 if refreshed else 1),
    )
    return new_state, info


class Move(NamedTuple):
    """A step's proposal before its estimate (``propose``; ``conclude`` ends the step).

    Attributes
    ----------
    position : pytree
        The proposed point.
    noise : Array or ()
        The proposal's correlated noise (``()`` without correlation).
    key_estimate : Array
        Key of the proposal's estimate.
    key_refresh : Array
        MCwM: key of the current point's fresh estimate.
    key_accept : Array
        Key of the MH test.
    """

    position: ArrayTree
    noise: Any
    key_estimate: Array
    key_refresh: Array
    key_accept: Array


def propose(rng_key: Array, state: PseudoMarginalState, sigma: Array, correlation: float | None = None) -> Move:
    """The first half of a step: x' = x + sigma z, the Crank-Nicolson move of the noise, the keys.

    ``build_kernel``'s step is ``propose``, the estimates, then ``conclude``, key for key.

    Parameters
    ----------
    rng_key : Array
        The step's key, split as the kernel splits it.
    state : PseudoMarginalState
        The current state.
    sigma : Array
        The random walk's scale (``as_top_level_api``).
    correlation : float, optional
        rho of the Crank-Nicolson move (None: no noise).

    Returns
    -------
    Move
    """
    rng_key = as_key(rng_key)
    key_proposal, key_accept = jax.random.split(rng_key, 2)
    key_estimate, key_refresh = jax.random.split(stream(rng_key, "estimate"), 2)
    move = normal_step(sigma)(key_proposal, state.position)
    new_position = jax.tree.map(jnp.add, state.position, move)
    if correlation is None:
        new_noise = ()
    else:  # Crank-Nicolson: reversible w.r.t. N(0, I), so the ratio has no noise term
        eps = jax.random.normal(stream(rng_key, "noise"), jnp.shape(state.noise))
        new_noise = correlation * state.noise + jnp.sqrt(1.0 - correlation**2) * eps
    return Move(new_position, new_noise, key_estimate, key_refresh, key_accept)


def conclude(state: PseudoMarginalState, move: Move, estimates: tuple,
             logprior_fn: Callable | None) -> tuple[PseudoMarginalState, PseudoMarginalInfo]:
    """The second half of a step: the MH test of ``move`` given its estimates.

    Parameters
    ----------
    state : PseudoMarginalState
        The current state.
    move : Move
        From ``propose``.
    estimates : tuple
        ``(log_est, aux)`` of the proposal, or ``(log_est, aux, current_log_est, current_aux)``
        (MCwM: the current point re-estimated).
    logprior_fn : callable or None
        ``position -> log p(position)``.

    Returns
    -------
    tuple
        ``(PseudoMarginalState, PseudoMarginalInfo)``.
    """
    new_log_est, new_aux = estimates[0], estimates[1]
    refreshed = len(estimates) == 4
    current = state._replace(log_estimate=estimates[2], aux=estimates[3]) if refreshed else state
    new_log_prior = jnp.asarray(logprior_fn(move.position) if logprior_fn else 0.0, jnp.float32)
    proposed = PseudoMarginalState(move.position, new_log_est, new_log_prior, new_aux, move.noise)
    return accept(move.key_accept, current, proposed, refreshed=refreshed)


def build_kernel(refresh_current: bool = False, has_aux: bool = False,
                 correlation: float | None = None) -> Callable:
    """The pseudo-marginal transition.

    Parameters
    ----------
    refresh_current : bool
        MCwM (True) or the exact kernel (False).
    has_aux : bool
        The estimator returns ``(log_estimate, aux)``.
    correlation : float, optional
        rho: the state carries ``noise`` and the estimator takes it (module docstring).

    Returns
    -------
    callable
        ``kernel(rng_key, state, log_estimate_fn, logprior_fn, sigma) -> (PseudoMarginalState,
        PseudoMarginalInfo)``.
    """
    if correlation is not None and refresh_current:
        raise ValueError("correlation is for the exact kernel (refresh_current=False): MCwM "
                         "re-estimates the current point, which has no stored noise to correlate with")

    def kernel(
        rng_key: Array,
        state: PseudoMarginalState,
        log_estimate_fn: Callable,
        logprior_fn: Callable | None,
        sigma: Array,
    ) -> tuple[PseudoMarginalState, PseudoMarginalInfo]:
        move = propose(rng_key, state, sigma, correlation)
        if refresh_current:
            # MCwM: a fresh estimate for the current point too, in the same vmapped call as the
            # proposal's (one batched pass: for our rollouts one early-exit loop over 2N episodes)
            both = jax.tree.map(lambda a, b: jnp.stack([a, b]), move.position, state.position)
            est, aux = jax.vmap(lambda k, x: call_estimator(log_estimate_fn, has_aux, k, x))(
                jnp.stack([move.key_estimate, move.key_refresh]), both)
            estimates = (est[0], jax.tree.map(lambda x: x[0], aux), est[1], jax.tree.map(lambda x: x[1], aux))
        else:
            estimates = call_estimator(log_estimate_fn, has_aux, move.key_estimate, move.position,
                                       None if correlation is None else move.noise)
        return conclude(state, move, estimates, logprior_fn)

    return kernel


def as_top_level_api(
    log_estimate_fn: Callable,
    sigma: Any,
    *,
    refresh_current: bool = False,
    logprior_fn: Callable | None = None,
    has_aux: bool = False,
    correlation: float | None = None,
    noise_shape: tuple[int, ...] | None = None,
) -> SamplingAlgorithm:
    """Pseudo-marginal random-walk MH as a ``blackjax.base.SamplingAlgorithm``.

    ``correlation`` (rho in [0, 1)) with ``noise_shape`` gives the correlated kernel: then
    ``log_estimate_fn(rng_key, position, noise)`` with ``noise ~ N(0, I)`` of ``noise_shape``.

    ``init(position, rng_key)`` estimates the likelihood at ``position``;
    ``step(rng_key, state)`` makes one MH step. With ``has_aux=True``
    ``log_estimate_fn`` returns ``(log_estimate, aux)`` and ``aux`` (a pytree of fixed
    structure, e.g. the mean return of the episodes) is kept in the state and the info.

    Parameters
    ----------
    log_estimate_fn : callable
        ``(rng_key, position) -> log-estimate`` (``(rng_key, position, noise)`` with
        ``correlation``), a non-negative unbiased estimate's log for the exact kernel.
    sigma : float, array or matrix
        The random walk's scale: a number, per-component scales, or a scale matrix S (moves S z).
    refresh_current : bool
        False: exact pseudo-marginal (Andrieu & Roberts 2009); True: MCwM, the current point
        re-estimated every step (not exact).
    logprior_fn : callable, optional
        ``position -> log p(position)``; None is flat.
    has_aux : bool
        ``log_estimate_fn`` returns ``(log_estimate, aux)``.
    correlation : float, optional
        rho in [0, 1): the correlated kernel (Crank-Nicolson moves of the estimator's noise).
    noise_shape : tuple of int, optional
        The noise's shape (with ``correlation``).

    Returns
    -------
    blackjax.base.SamplingAlgorithm
        ``init(position, rng_key)`` and ``step(rng_key, state) -> (state, PseudoMarginalInfo)``.
    """
    if not callable(log_estimate_fn):
        raise ValueError("log_estimate_fn must be callable (rng_key, position) -> log-estimate")
    if logprior_fn is not None and not callable(logprior_fn):
        raise ValueError("logprior_fn must be a callable position -> log-prior, or None")
    sigma = check_sigma(sigma)
    correlation, noise_shape = check_correlation(correlation, noise_shape)
    kernel = build_kernel(bool(refresh_current), has_aux, correlation)

    def init_fn(position: ArrayTree, rng_key: Array) -> PseudoMarginalState:
        return init(position, rng_key, log_estimate_fn, logprior_fn, has_aux, noise_shape)

    def step_fn(rng_key: Array, state: PseudoMarginalState):
        return kernel(rng_key, state, log_estimate_fn, logprior_fn, sigma)

    return SamplingAlgorithm(init_fn, step_fn)
