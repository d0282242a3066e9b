"""Differential-evolution population moves (``kernels.differential_evolution``): exact on a
known target with a noisy likelihood, a planted asymmetric proposal caught, sharded like any
kernel, and its rules (even chains, at least 4) enforced."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.kernels import differential_evolution as de

from test_pseudo_marginal import COV, MEAN, PREC, noisy, z_scores

Z = 3.5  # the chains of a population are coupled: a little more room than independent chains


def _logpdf(x):
    d = x - jnp.asarray(MEAN, jnp.float32)
    return -0.5 * d @ jnp.asarray(PREC, jnp.float32) @ d


def _run(chains=16, steps=6000, seed=0, log_sd=1.0):
    algo = de.as_top_level_api(noisy(_logpdf, log_sd), 2, jitter=0.05)
    x0 = np.random.default_rng(seed).multivariate_normal(MEAN, COV, chains).astype(np.float32)
    return cm.sample(algo, jax.random.key(seed), num_chains=chains, num_steps=steps,
                     initial_positions=jnp.asarray(x0), progress=False)


def test_recovers_a_correlated_gaussian_under_heavy_noise():
    """Means, variances and covariance of a correlated 2-D Gaussian with log-normal estimator
    noise of log-sd 1, within Z MCSE: fails on a non-exact population move (a chain moved with
    its own half's differences, the estimate refreshed, the other half's positions taken after
    they moved in the same phase)."""
    res = _run()
    z = z_scores(res.positions[:, 1000:])
    assert max(z.values()) < Z, z
    acc = float(np.mean(np.asarray(res.infos.is_accepted)))
    assert 0.05 < acc < 0.9, acc


def test_a_planted_asymmetric_proposal_fails(monkeypatch):
    """theta + s (z_a - theta): the move depends on the moving chain itself, so the proposal is
    not symmetric and MH without a Hastings term samples the wrong law; the z-test sees it."""

    def biased(key, theta, others, scale, jitter, jump_probability):
        k_pick, k_eps = jax.random.split(key)
        a = jax.random.randint(k_pick, (), 0, others.shape[0])
        return theta + 0.5 * (others[a] - theta) + jitter * jax.random.normal(k_eps, theta.shape)

    monkeypatch.setattr(de, "differential_proposal", biased)
    res = _run(steps=3000, seed=1)
    z = z_scores(res.positions[:, 500:])
    assert max(z.values()) > 5, z


def test_chains_move_in_two_halves_against_the_other():
    """With no jitter and no jumps, every proposal of an even chain is s (z_a - z_b) for two odd
    chains' positions at the step's start, and every odd chain's is a difference of the even
    chains' positions *after* they moved; each chain calls the estimator once and the info is
    in chain order. Fails if a half drew on its own half, on stale positions, or on itself."""
    s = 0.7
    algo = de.as_top_level_api(noisy(_logpdf, 0.0), 2, de_scale=s, jitter=0.0, jump_probability=0.0)
    x0 = jnp.asarray(np.random.default_rng(3).normal(size=(6, 2)).astype(np.float32) * 2)
    states = jax.vmap(algo.init)(x0, jax.random.split(jax.random.key(0), 6))
    for step in range(5):
        start = np.asarray(states.position)
        new, info = jax.jit(algo.step)(jax.random.split(jax.random.key(10 + step), 6), states)
        moves = np.asarray(new.position) - start  # the accepted chains' moves
        after_even = np.where(np.arange(6)[:, None] % 2 == 0, np.asarray(new.position), start)
        for c in range(6):
            if not bool(info.is_accepted[c]):
                continue
            pool = start[1::2] if c % 2 == 0 else after_even[0::2]
            diffs = [s * (pool[i] - pool[j]) for i in range(3) for j in range(3) if i != j]
            assert min(np.abs(moves[c] - d).max() for d in diffs) < 1e-5, (step, c)
        assert (np.asarray(info.num_estimates) == 1).all() and np.asarray(info.is_accepted).shape == (6,)
        states = new


@pytest.mark.parametrize("chains", [2, 3, 5])
def test_needs_an_even_number_of_chains_from_4(chains):
    with pytest.raises(ValueError, match="num_chains"):
        cm.sample(models.get("gridworld").algorithm("de", num_episodes=2), jax.random.key(0), num_chains=chains,
                  num_steps=2, progress=False)


def test_bad_options_are_named():
    m = models.get("gridworld")
    for kw, name in ((dict(de_scale=0.0), "de_scale"), (dict(jitter=-1.0), "jitter"),
                     (dict(jump_probability=2.0), "jump_probability"), (dict(sigma=0.5), "unknown")):
        with pytest.raises(ValueError, match=name):
            m.algorithm("de", **kw)
