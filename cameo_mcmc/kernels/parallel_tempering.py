"""Non-reversible parallel tempering (NRPT, Syed, Bouchard-Côté, Deligiannidis & Doucet 2021)
over the pseudo-marginal, MCwM and CAMEO kernels.

K replicas sit on a ladder 0 <= beta_1 < ... < beta_K = 1 of inverse temperatures on the
utility. Level k targets

    pi_k(theta) ∝ p(theta) q(theta)^((1 - beta_k)^a) E[exp(beta_k G / T)]

(``q`` an optional proper *reference*, none by default: the prior is untempered; a = 1 is
Syed et al.'s linear path, ``reference_power`` a > 1 fades the reference faster near
beta = 1, where a flat prior lets the cold replica's |theta| grow), and its
replica is moved by the wrapped kernel with the estimator log U_k = logsumexp(beta_k G_i / T)
- log N over N episodes. Every step is (1) one local move at every level, then (2) a
deterministic swap round: at even steps the pairs (1, 2), (3, 4), ..., at odd steps (2, 3),
(4, 5), ... propose to exchange their replicas (the non-reversible "DEO" scheme, whose
index process sweeps the ladder instead of diffusing on it).

Exactness for pseudo-marginal replicas (docs/design.md §4): a replica is (theta, its N episodes'
log-utilities ell_i = G_i / T). Level k's extended target is
p(theta) q(theta)^(1-beta_k) g(episodes | theta) mean_i exp(beta_k ell_i), whose theta-marginal
is pi_k. A swap exchanges (theta, episodes) between two levels and is accepted with

    min(1, U_i(b) U_j(a) / (U_i(a) U_j(b))) · (reference terms),

each level's estimate recomputed from the *stored* ell of the replica it would receive; the
episode law g cancels, so the product of the extended targets is invariant and the beta = 1
replica is an exact pseudo-marginal chain on p(theta) E[exp(G / T)]. MCwM replicas
(``refresh_current=True``) re-estimate their current point every step, as MCwM does: biased
at every level, the swap uses the latest estimates. CAMEO replicas: Phi (the curiosity
network) stays with its level and learns from whichever replica visits; a swap is scored
with each level's own Phi on the episodes it would receive (R = mu G + lambda L_Phi); the
targets move while Phi learns, as for CAMEO itself.

The ladder is fixed during sampling (a fixed-target chain); ``adapt`` chooses it from
preliminary runs by equalising the swap rejection rates (Syed et al.'s communication
barrier Lambda, their Sec. 5), and suggests K ~ 2 Lambda + 1.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from blackjax.base import SamplingAlgorithm

from ..envs.base import Array
from ..keys import as_key, stream
from .base import core
from .ladder import check_betas, communication_barrier, equalise, ladder
from .replicas import Replica, cameo_replica, pseudo_marginal_replica

__all__ = ["Replica",
           "TemperingInfo", "TemperingState", "as_top_level_api", "build_kernel", "cameo_replica",
           "check_betas", "communication_barrier", "equalise", "init", "ladder", "pseudo_marginal_replica",
           "rescale", "retemper"]

ArrayTree = Any


class TemperingState(NamedTuple):
    """One chain's ladder of replicas.

    Attributes
    ----------
    position : pytree
        The beta = 1 replica's position (what ``sample`` records as the chain).
    replicas : pytree
        The wrapped kernel's states, leading axis [level]; level k at ``betas[k]``.
    betas : Array
        [K], increasing, ``betas[-1] == 1``.
    index : Array
        [K] int32: which replica (by its id) is at each level.
    phase : Array
        [K] int32 per replica id: 0, 1 (seen beta_1), 2 (then seen beta_K).
    round_trips : Array
        [K] int32 per replica id: beta_1 -> beta_K -> beta_1 tours.
    step : Array
        int32, steps taken (its parity picks the swap pairs).
    scales : Array
        [K] each level's proposal scale as a multiple of sigma (1 unless adapted).
    """

    position: ArrayTree
    replicas: Any
    betas: Array
    index: Array
    phase: Array
    round_trips: Array
    step: Array
    scales: Array


class TemperingInfo(NamedTuple):
    """One NRPT step of one chain: ``KernelInfo``'s fields first (the beta = 1 level's;
    ``env_steps`` of all levels), then the ladder's.

    Attributes
    ----------
    acceptance_rate, is_accepted, is_nonfinite, env_steps, current_log_estimate,
    proposal_log_estimate, current_log_prior, proposal_log_prior
        ``KernelInfo``'s, in its order (``kernels.info``; tests/kernels/test_specs.py checks it).
    cold : Any
        The wrapped kernel's info at beta = 1.
    level_acceptance_rate : Array
        [K] local-move acceptance per level.
    swap_rate : Array
        [K-1] min(1, swap ratio) of each adjacent pair, proposed or not.
    swap_proposed : Array
        [K-1] this step's pairs (even or odd).
    swap_accepted : Array
        [K-1] the pairs that swapped.
    index : Array
        [K] the replica at each level after the swaps.
    level_mean_return : Array
        [K] each level's stored mean return.
    round_trips : Array
        Round trips so far, all replicas.
    """

    acceptance_rate: Array
    is_accepted: Array
    is_nonfinite: Array
    env_steps: Array
    current_log_estimate: Array
    proposal_log_estimate: Array
    current_log_prior: Array
    proposal_log_prior: Array
    cold: Any
    level_acceptance_rate: Array
    swap_rate: Array
    swap_proposed: Array
    swap_accepted: Array
    index: Array
    level_mean_return: Array
    round_trips: Array


def _level_keys(rng_key: Array, num_levels: int) -> tuple[Array, Array]:
    """Level K-1 (beta = 1) steps with ``rng_key`` itself, so one level is the wrapped
    kernel under the same key; the hotter levels and the swap round use
    ``split(stream(rng_key, "tempering"), K)``."""
    others = jax.random.split(stream(rng_key, "tempering"), num_levels)
    keys = jnp.concatenate([others[: num_levels - 1], rng_key[None]], axis=0)
    return keys, others[num_levels - 1]


def _swap_round(replica: Replica, key_swap: Array, replicas, state: TemperingState):
    """The DEO swap round after the local moves: (replicas, index, rate, proposed, accepted)."""
    betas, K = state.betas, state.betas.shape[0]
    if K == 1:
        return replicas, state.index, jnp.zeros(0), jnp.zeros(0, bool), jnp.zeros(0, bool)
    take = lambda tree, i: jax.tree.map(lambda x: x[i], tree)  # noqa: E731
    lo, hi = take(replicas, jnp.arange(K - 1)), take(replicas, jnp.arange(1, K))
    b_lo, b_hi = betas[:-1], betas[1:]
    ld = jax.vmap(replica.log_density)
    log_ratio = (ld(hi, lo, b_lo) + ld(lo, hi, b_hi)) - (ld(lo, lo, b_lo) + ld(hi, hi, b_hi))
    log_ratio = jnp.where(jnp.isnan(log_ratio), -jnp.inf, log_ratio)
    rate = jnp.exp(jnp.minimum(log_ratio, 0.0))
    proposed = (jnp.arange(K - 1) % 2) == (state.step % 2)
    u = jax.random.uniform(key_swap, (K - 1,))
    accepted = proposed & (jnp.log(u) < log_ratio)
    # Level k takes level k+1's replica when pair k swaps, level k-1's when pair k-1 does.
    up = jnp.concatenate([accepted, jnp.zeros(1, bool)]).astype(jnp.int32)
    down = jnp.concatenate([jnp.zeros(1, bool), accepted]).astype(jnp.int32)
    perm = jnp.arange(K) + up - down
    moving = take(replicas, perm)
    return jax.vmap(replica.settle)(moving, replicas, betas), state.index[perm], rate, proposed, accepted


def build_kernel(replica: Replica) -> Callable:
    """NRPT's transition: local moves at every level, then a DEO swap round.

    Parameters
    ----------
    replica : Replica
        One level's kernel (``pseudo_marginal_replica``, ``cameo_replica``).

    Returns
    -------
    callable
        ``kernel(rng_key, state) -> (TemperingState, TemperingInfo)``.
    """

    def kernel(rng_key: Array, state: TemperingState) -> tuple[TemperingState, TemperingInfo]:
        betas = state.betas
        K = betas.shape[0]
        keys, key_swap = _level_keys(as_key(rng_key), K)
        replicas, infos = jax.vmap(replica.step)(keys, state.replicas, betas, state.scales)

        replicas, index, rate, proposed, accepted = _swap_round(replica, key_swap, replicas, state)

        # Round trips (Syed et al.): a replica at beta_1 after beta_K after beta_1 completes one.
        hot, cold = index[0], index[K - 1]
        phase, trips = state.phase, state.round_trips
        trips = trips.at[hot].add(jnp.where((phase[hot] == 2) & (K > 1), 1, 0))
        phase = phase.at[hot].set(1)
        phase = phase.at[cold].set(jnp.where(phase[cold] == 1, 2, phase[cold]))

        cold_info = jax.tree.map(lambda x: x[K - 1], infos)
        new_state = TemperingState(
            position=jax.tree.map(lambda x: x[K - 1], replicas.position),
            replicas=replicas, betas=betas, index=index, phase=phase, round_trips=trips,
            step=state.step + 1, scales=state.scales)
        info = TemperingInfo(
            *core(cold_info)._replace(env_steps=jnp.sum(infos.env_steps).astype(jnp.int32)),
            cold=cold_info, level_acceptance_rate=infos.acceptance_rate, swap_rate=rate,
            swap_proposed=proposed, swap_accepted=accepted, index=index,
            level_mean_return=jax.vmap(replica.mean_return)(replicas), round_trips=jnp.sum(trips))
        return new_state, info

    return kernel


def init(replica: Replica, positions: ArrayTree, rng_key: Array, betas: Array) -> TemperingState:
    """Every level of one chain's ladder.

    Parameters
    ----------
    replica : Replica
        One level's kernel.
    positions : pytree
        Leading [K] axis: level k starts at ``positions[k]``.
    rng_key : Array
        Level K-1 (beta = 1) initialises with this key itself, the others from its stream.
    betas : Array
        [K] inverse temperatures (``check_betas``).

    Returns
    -------
    TemperingState
    """
    betas = jnp.asarray(betas, jnp.float32)
    K = betas.shape[0]
    keys, _ = _level_keys(as_key(rng_key), K)  # level K-1 initialises with rng_key itself
    replicas = jax.vmap(replica.init)(positions, keys, betas)
    return TemperingState(
        position=jax.tree.map(lambda x: x[K - 1], positions), replicas=replicas, betas=betas,
        index=jnp.arange(K, dtype=jnp.int32), phase=jnp.zeros(K, jnp.int32),
        round_trips=jnp.zeros(K, jnp.int32), step=jnp.int32(0), scales=jnp.ones(K, jnp.float32))


def as_top_level_api(
    log_terms_fn: Callable,
    sigma: Any,
    betas: Any,
    *,
    refresh_current: bool = False,
    logprior_fn: Callable | None = None,
    reference_fn: Callable | None = None,
    has_aux: bool = False,
) -> SamplingAlgorithm:
    """NRPT over the pseudo-marginal kernel for any estimator U_hat = mean_i exp(ell_i).

    Parameters
    ----------
    log_terms_fn : callable
        ``(key, x) -> ell [N]`` (or ``(ell, aux)`` with ``has_aux``): the per-episode terms,
        which a level at beta scores as log mean_i exp(beta ell_i).
    sigma : float, array or matrix
        The random walk's scale at every level (``rescale`` sets per-level multiples).
    betas : array_like
        0 <= beta_1 < ... < beta_K = 1.
    refresh_current : bool
        MCwM levels (True) or exact ones (False).
    logprior_fn : callable, optional
        ``x -> log p(x)``; None is flat.
    reference_fn : callable, optional
        log q of a proper reference (level k's target has q^(1 - beta_k)), needed when
        beta_1 = 0 and the prior is improper.
    has_aux : bool
        ``log_terms_fn`` returns ``(ell, aux)``.

    Returns
    -------
    blackjax.base.SamplingAlgorithm
        ``init(position, rng_key)`` starts every level at ``position``; ``step(rng_key,
        state)`` makes the local moves and one swap round. The state's ``position`` is the
        beta = 1 replica's: ``sample`` records it as the chain.
    """
    b = jnp.asarray(check_betas(betas), jnp.float32)
    replica = pseudo_marginal_replica(log_terms_fn, sigma, refresh_current=refresh_current,
                                      logprior_fn=logprior_fn, reference_fn=reference_fn,
                                      has_aux=has_aux)
    K = b.shape[0]

    def init_fn(position, rng_key):
        positions = jax.tree.map(lambda x: jnp.broadcast_to(x, (K,) + jnp.shape(x)), position)
        return init(replica, positions, rng_key, b)

    return SamplingAlgorithm(init_fn, build_kernel(replica))


# --- models: pt-pm, pt-mcwm, pt-cameo -----------------------------------------------------------


def retemper(algorithm, state: TemperingState, betas: Any) -> TemperingState:
    """The chains moved onto a new ladder of the same length (the replicas stay).

    Parameters
    ----------
    algorithm : ModelAlgorithm
        From ``tempered`` (its ``replica`` recomputes a level's terms).
    state : TemperingState
        The chains' states, leading [chain] axis.
    betas : array_like
        The new ladder, as many levels.

    Returns
    -------
    TemperingState
        Each level's stored estimate and prior recomputed at its new beta.
    """
    b = jnp.asarray(check_betas(betas), jnp.float32)
    replica = algorithm.replica

    def one(st):
        if b.shape[0] != st.betas.shape[0]:
            raise ValueError(f"retemper needs {st.betas.shape[0]} levels, got {b.shape[0]}")
        reps = jax.vmap(replica.settle)(st.replicas, st.replicas, b)
        return st._replace(replicas=reps, betas=b)

    return jax.vmap(one)(state)


def rescale(state: TemperingState, scales: Any) -> TemperingState:
    """Each level's proposal scale set, the same for every chain.

    The kernel never changes them: a fixed scale per level is a fixed kernel.

    Parameters
    ----------
    state : TemperingState
        The chains' states, leading [chain] axis.
    scales : array_like
        [K] multiples of sigma, finite and > 0.

    Returns
    -------
    TemperingState
    """
    s = np.asarray(scales, np.float64).reshape(-1)
    if s.shape[0] != state.scales.shape[-1] or not np.all(np.isfinite(s)) or not np.all(s > 0):
        raise ValueError(f"scales must be {state.scales.shape[-1]} finite numbers > 0, got {scales!r}")
    return state._replace(scales=jnp.broadcast_to(jnp.asarray(s, jnp.float32), state.scales.shape))
