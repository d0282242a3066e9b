"""The model's episodes as the tempered SMC kernel's noisy estimator (``kernels.smc_model``):
the episodes' normals u, the starts stored in u or drawn anew (stratified in blocks, a Latin
hypercube moved with u), and the values the levels weigh."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.special import ndtr, ndtri

from ..envs.base import Array
from ..episodes.engines import episodes
from ..episodes.estimators import UtilityEstimator, log_utility
from . import smc as core

__all__ = ["COUNTS_SEED", "latin_uniforms", "model_estimator"]


def stratified_uniforms(rng_key, num_episodes: int, width: int, block: int):
    """Fresh reset uniforms ``[num_episodes, width]``, a Latin hypercube in each block of
    ``block`` episodes: in every column, each of the block's ``block`` strata holds one episode.
    Each episode's resets are uniform (its law is the env's), the episodes of a block are not
    independent, the blocks are."""
    k_perm, k_jitter = jax.random.split(rng_key)
    blocks = num_episodes // block
    perm = jax.vmap(lambda k: jax.random.permutation(k, block))(jax.random.split(k_perm, blocks * width))
    strata = perm.reshape(blocks, width, block).transpose(0, 2, 1).reshape(num_episodes, width)
    u = (strata + jax.random.uniform(k_jitter, (num_episodes, width))) / block
    return jnp.minimum(u, 1.0 - 2.0 ** -24)


def latin_uniforms(z: Array, block: int) -> Array:
    """Reset uniforms ``[n, W]`` as a function of normals ``z`` ``[n, 2W]``: in each block of
    ``block`` episodes and each column, the ranks of the first W normals are the strata (a uniform
    random permutation: the normals are iid) and Phi of the other W the positions within them.
    The law is ``stratified_uniforms``'s; a Crank-Nicolson move of z moves the starts a little,
    keeps one episode in every stratum, and swaps strata when two ranks cross.

    Parameters
    ----------
    z : Array
        ``[n, 2W]`` standard normals, n a multiple of ``block``.
    block : int
        The episodes of one hypercube.

    Returns
    -------
    Array
        ``[n, W]`` uniforms in [0, 1).
    """
    n, w2 = z.shape
    w = w2 // 2
    z1 = z[:, :w].reshape(n // block, block, w)
    ranks = jnp.argsort(jnp.argsort(z1, axis=1), axis=1).reshape(n, w)
    u = (ranks + ndtr(z[:, w:])) / block
    return jnp.minimum(u, 1.0 - 2.0 ** -24)


COUNTS_SEED = 0  # the counts' SimHash projection (fixed: the episodes' keys do not change with the counts)


def model_estimator(model, temperature: float, gamma: float, utility: str, resets: str,
                    block: int, stored: bool = False, counts=None, engine: str = "lockstep") -> core.NoisyEstimator:
    """The model's episodes as ``kernels.smc``'s estimator: values the discounted returns, the
    log-estimate ``log_utility`` at T, extras the undiscounted returns and lengths (and, with
    ``counts``, each episode's visited keys, ``extras["visited"]``).

    ``resets`` (module docstring): without ``stored`` (and not common) drawn anew at each
    evaluation from its key; with ``stored`` part of u (normal quantiles of the reset uniforms,
    after the actions' normals), drawn from their law by ``draw`` and anew by ``refresh``
    (Crank-Nicolson where common), so a move with u fixed compares theta and theta' on the same
    starts. ``block``: the stratified blocks' size. ``engine`` (resolved, ``episodes.engines``):
    what runs the episodes; the counts read trajectories (lock-step).

    Parameters
    ----------
    model : Model
    temperature, gamma : float
    utility, resets : str
    block : int
    stored : bool
    counts : episodes.novelty.Counts, optional
    engine : str

    Returns
    -------
    NoisyEstimator
    """
    env, policy = model.env, model.policy
    width = int(env.reset_uniforms)
    keep = (stored or resets in ("common", "common-stratified")) and width > 0  # the resets stored in u
    latin = keep and resets == "common-stratified"  # u drives a Latin hypercube of the starts
    noise = UtilityEstimator(env, policy, 1, temperature, gamma, utility)
    h = int(noise.noise_shape[1])  # the actions' normals of an episode; the stored resets after them
    stored_u = _StoredResets(h, 2 * width, "common", block) if latin else _StoredResets(h, width, resets, block)

    def values(rng_key, theta, z):
        n = z.shape[0]
        actions, resets_u = noise.uniforms(z)
        k_resets, k_roll = jax.random.split(rng_key)
        if keep:
            resets_u = latin_uniforms(z[:, h:], block) if latin else ndtr(z[:, h:])
        elif resets == "stratified" and width and n % block == 0:
            resets_u = stratified_uniforms(k_resets, n, width, block)
        traj = episodes(engine, env, policy, theta, k_roll, n, action_uniforms=actions, reset_uniforms=resets_u)
        extras = {"returns": traj.returns(1.0), "lengths": traj.lengths.astype(jnp.int32)}
        if counts is not None:
            start = counts.init(jax.random.key(COUNTS_SEED))
            one = lambda t: counts.visited(start, jax.tree.map(lambda x: x[None], t)) > 0  # noqa: E731
            extras["visited"] = jax.vmap(one)(traj)
        return traj.returns(gamma), extras

    def log_estimate(v):
        return log_utility(v, temperature, utility)

    return core.NoisyEstimator(values, log_estimate, h + stored_u.width if keep else h,
                               lambda extras: jnp.sum(extras["lengths"]),
                               stored_u.draw if keep else None, stored_u.refresh if keep else None)


class _StoredResets(NamedTuple):
    """u with the resets in it: ``h`` actions' normals, then ``width`` normal quantiles of the
    reset uniforms (``model_estimator``)."""

    h: int
    width: int
    resets: str
    block: int

    def reset_normals(self, rng_key, n):
        if self.resets == "stratified" and n % self.block == 0:
            return ndtri(stratified_uniforms(rng_key, n, self.width, self.block))
        return jax.random.normal(rng_key, (n, self.width))

    def draw(self, rng_key, n):
        k_actions, k_resets = jax.random.split(rng_key)
        return jnp.concatenate([jax.random.normal(k_actions, (n, self.h)), self.reset_normals(k_resets, n)], axis=1)

    def refresh(self, rng_key, z, rho):
        k_actions, k_resets = jax.random.split(rng_key)
        cn = lambda x, k: rho * x + jnp.sqrt(1.0 - rho ** 2) * jax.random.normal(k, x.shape)  # noqa: E731
        h = self.h
        resets_z = cn(z[:, h:], k_resets) if self.resets == "common" else self.reset_normals(k_resets, z.shape[0])
        return jnp.concatenate([cn(z[:, :h], k_actions), resets_z], axis=1)
