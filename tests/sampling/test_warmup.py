"""Warmup adaptation of the random walk (``sampling.warmup``): the scale reaches its target
acceptance, the pooled covariance learns the target's shape, and the retained draws come from
the frozen kernel only, exact under a noisy likelihood."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.sampling import warmup

from kernels.test_pseudo_marginal import COV, MEAN, Z, gauss_logpdf_jax, noisy, z_scores


def _make(log_sd):
    return lambda sigma: cm.pseudo_marginal(noisy(gauss_logpdf_jax, log_sd), sigma)


def _adapt(log_sd=0.0, chains=8, steps=1500, target=0.3, covariance=False, start=0.0, seed=0):
    x0 = jnp.broadcast_to(jnp.asarray(MEAN, jnp.float32) + start, (chains, 2))
    return warmup.adapt_scale(_make(log_sd), jax.random.key(seed), num_chains=chains, num_steps=steps,
                              initial_positions=x0, sigma=0.5, target_acceptance=target, covariance=covariance)


@pytest.mark.parametrize("target", [0.15, 0.4])
def test_the_scale_reaches_the_target_acceptance(target):
    """Over the last half of warmup each chain accepts at the target within 0.06 (an exact 2-D
    Gaussian, started at a scale several times too small): fails on the Robbins-Monro step's sign
    flipped, a gain that never decays or one that decays so fast the scale cannot move."""
    w = _adapt(target=target)
    assert np.all(np.abs(w.acceptance - target) < 0.06), w.acceptance
    assert w.num_steps == 1500 and np.ndim(w.sigma) == 0
    assert (np.exp(w.log_scale) > 2).all()  # it grew from 0.5 toward the Gaussian's scale


def test_the_pooled_covariance_learns_the_shape():
    """The frozen scale matrix S (moves S z) has S S^T proportional to the target's covariance:
    the correlation 0.8 / sqrt(2) and the variance ratio 2 within sampling error. Fails on S
    taken as the covariance itself (not its Cholesky factor) or on a window that never fills."""
    w = _adapt(covariance=True, steps=2000, chains=16)
    s = np.asarray(w.sigma)
    assert s.shape == (2, 2) and np.allclose(s, np.tril(s))
    c = s @ s.T
    rho = c[0, 1] / np.sqrt(c[0, 0] * c[1, 1])
    assert abs(rho - COV[0, 1] / np.sqrt(COV[0, 0] * COV[1, 1])) < 0.1, rho
    assert 1.5 < c[1, 1] / c[0, 0] < 2.7, c


def test_retained_draws_are_the_frozen_kernels_and_exact_under_noise():
    """Warmup starts 8 sd away and adapts under log-normal estimator noise of log-sd 1; the
    frozen kernel's draws from the warmed-up states match the Gaussian's moments within Z MCSE.
    Fails if the returned states were not where warmup left the chains (the retained run would
    start 8 sd away: the first-draw check and the z-test), or if the frozen kernel built from
    the returned scale matrix were not exact under the noise."""
    w = _adapt(log_sd=1.0, chains=16, steps=800, covariance=True, start=8.0, seed=1)
    res = cm.sample(_make(1.0)(w.sigma), jax.random.key(2), num_chains=16, num_steps=8000,
                    initial_state=w.state, progress=False)
    z = z_scores(res.positions)
    assert max(z.values()) < Z, z
    assert np.all(np.asarray(res.positions[:, 0, 0]) < 5)  # the chains began where warmup left them


def test_sample_adapted_spends_one_budget_and_records_the_warmup():
    """``sample_adapted`` on a model: the warmup's env steps and the frozen run's add up to the
    budget (within one segment), the result holds only retained draws, and the frozen scale is
    the run's recorded sigma, also in the InferenceData attrs. Fails if warmup's cost were left
    out of the budget."""
    model = models.get("gridworld")
    budget = 4 * 40_000
    res = warmup.sample_adapted(model, jax.random.key(0), num_chains=4, warmup_steps=100, budget=budget,
                                warmup_budget=budget // 2, num_episodes=2)
    meta = res.metadata
    spent = meta["adaptation_env_steps"] + meta["env_steps"]
    assert budget <= spent < budget + 25 * 4 * 2 * model.env.max_steps
    assert res.positions.shape[1] == meta["num_steps"]
    assert meta["hyperparameters"]["sigma"] == pytest.approx(meta["warmup"]["sigma"], rel=1e-6)
    assert meta["warmup"]["num_steps"] <= 100
    attrs = cm.diagnostics.to_inference_data(res, model).posterior.attrs
    assert json.loads(attrs["warmup"])["sigma"] == pytest.approx(meta["warmup"]["sigma"])
    assert attrs["adaptation_env_steps"] == meta["adaptation_env_steps"]


def test_arguments_are_checked():
    with pytest.raises(ValueError, match="target_acceptance"):
        _adapt(target=1.0, steps=5)
    with pytest.raises(ValueError, match="kernel must be"):
        warmup.sample_adapted(models.get("gridworld"), jax.random.key(0), kernel="cameo", num_chains=4,
                              warmup_steps=5, num_steps=5)
    with pytest.raises(ValueError, match="not both"):
        warmup.sample_adapted(models.get("gridworld"), jax.random.key(0), num_chains=4, warmup_steps=5)


def test_warmup_refuses_a_population_kernel_in_one_line():
    """The warmup steps one chain at a time (vmapped): a population kernel's step would be
    handed a single chain and fail deep inside; it is refused before anything runs."""
    import jax
    import jax.numpy as jnp
    import pytest

    from cameo_mcmc import models
    from cameo_mcmc.sampling.warmup import adapt_scale

    model = models.get("gridworld")
    with pytest.raises(ValueError, match="population kernel"):
        adapt_scale(lambda s: model.algorithm("de", num_episodes=2), jax.random.key(0), num_chains=4, num_steps=2,
                    initial_positions=jnp.zeros((4, model.policy.num_params)), sigma=0.5)
