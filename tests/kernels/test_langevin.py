"""Pseudo-marginal Langevin (``kernels.langevin``): exact on known targets with noisy
likelihoods and noisy gradients (MCSE z-tests), a planted missing Hastings term caught, and the
episodes' likelihood-ratio gradient equal to its definition and pointing uphill."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_pseudo_marginal import COV, MEAN, PREC, Z, z_scores

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.episodes.estimators import UtilityEstimator, likelihood_ratio_gradient
from cameo_mcmc.episodes.rollout import rollout
from cameo_mcmc.kernels import langevin

SCALE = 0.9 * np.linalg.cholesky(COV)  # a matrix scale: the move S z has covariance S S^T


def _noisy_with_gradient(log_sd=1.0, grad_sd=0.5):
    """log L_hat = log N(x; MEAN, COV) + log-normal noise of mean 1, and its gradient plus
    N(0, grad_sd^2) noise: both from the same key, as the episodes give both."""
    prec, mean = jnp.asarray(PREC, jnp.float32), jnp.asarray(MEAN, jnp.float32)

    def estimate(key, x):
        k1, k2 = jax.random.split(key)
        d = x - mean
        log_est = -0.5 * d @ prec @ d + log_sd * jax.random.normal(k1) - 0.5 * log_sd**2
        return log_est, -prec @ d + grad_sd * jax.random.normal(k2, x.shape)

    return estimate


def _run(algorithm, chains=16, steps=12_000, seed=0):
    x0 = np.random.default_rng(seed).multivariate_normal(MEAN, COV, chains).astype(np.float32)
    return cm.sample(algorithm, jax.random.key(seed), num_chains=chains, num_steps=steps,
                     initial_positions=jnp.asarray(x0), progress=False)


@pytest.mark.parametrize("max_drift", [None, 0.3])
def test_recovers_a_correlated_gaussian_under_heavy_noise(max_drift):
    """Means, variances and covariance within Z MCSE with log-sd-1 estimator noise and a noisy
    gradient, a matrix scale, with and without the truncated drift: fails on a Hastings term
    that uses the current point's gradient for the reverse move, or a drift that is not S S^T g / 2."""
    alg = cm.pseudo_marginal_langevin(_noisy_with_gradient(), SCALE, max_drift=max_drift)
    res = _run(alg)
    z = z_scores(res.positions[:, 1000:])
    assert max(z.values()) < Z, z
    acc = float(np.mean(np.asarray(res.infos.is_accepted)))
    assert 0.1 < acc < 0.95, acc


def test_the_correlated_kernel_is_exact_too():
    """With the estimator's noise an auxiliary N(0, I) variable moved by Crank-Nicolson
    (rho = 0.9), the chain still samples the Gaussian: fails if the stored noise were not the
    point's (e.g. the proposal's noise kept after a rejection)."""
    prec, mean = jnp.asarray(PREC, jnp.float32), jnp.asarray(MEAN, jnp.float32)

    def estimate(key, x, noise):
        d = x - mean
        return -0.5 * d @ prec @ d + noise[0] - 0.5, -prec @ d + 0.5 * noise[1:]

    alg = cm.pseudo_marginal_langevin(estimate, SCALE, correlation=0.9, noise_shape=(3,))
    res = _run(alg, steps=16_000, seed=2)
    z = z_scores(res.positions[:, 1000:])
    assert max(z.values()) < Z, z


def test_a_planted_missing_hastings_term_fails(monkeypatch):
    """The Langevin proposal is not symmetric: MH without log q(x | x') - log q(x' | x) is a
    biased sampler (too wide at this step size), and the z-test must see it."""
    original = langevin.accept
    monkeypatch.setattr(langevin, "accept", lambda key, cur, prop, log_hastings=0.0: original(key, cur, prop))
    alg = cm.pseudo_marginal_langevin(_noisy_with_gradient(log_sd=0.3), 1.8 * np.linalg.cholesky(COV))
    res = _run(alg, steps=8000, seed=1)
    z = z_scores(res.positions[:, 1000:])
    assert max(z.values()) > 5, z


def _episodes(model, seed=0, n=6):
    theta = model.policy.init(jax.random.key(seed))
    traj = rollout(model.env, model.policy, theta, jax.random.key(seed + 1), n)
    return theta, traj


@pytest.mark.parametrize("utility", ["mean-exp", "exp-mean"])
def test_the_likelihood_ratio_gradient_is_its_definition(utility):
    """The gradient at theta of the log of the utility's importance-sampled estimate at theta'
    from theta's own episodes (weights p_theta'(tau_i) / p_theta(tau_i)), less the mean score
    (a zero-mean baseline), by autodiff: an independent route to sum_i c_i S_i. Fails on scores
    that count the padded steps after an episode ends, or the wrong temperature (exp-mean's
    (E[exp(G / (N T))])^N has N T inside and N outside)."""
    model = models.get("cartpole")
    theta, traj = _episodes(model)
    g, t = traj.returns(1.0), 7.0
    n = g.shape[0]
    outside, temp = (n, n * t) if utility == "exp-mean" else (1.0, t)

    def log_lik(th):
        lp = model.policy.log_prob(th, traj.obs, traj.actions)  # [N, H]
        return jnp.sum(jnp.where(traj.mask, lp, 0.0), axis=-1)

    def surrogate(th):
        log_r = log_lik(th) - jax.lax.stop_gradient(log_lik(theta))
        log_estimate = jax.scipy.special.logsumexp(g / temp + log_r) - jnp.log(n)
        return outside * (log_estimate - jnp.mean(log_r))

    expected = np.asarray(jax.grad(surrogate)(theta))
    got = np.asarray(likelihood_ratio_gradient(model.policy, theta, traj, g, t, utility))
    np.testing.assert_allclose(got, expected, rtol=2e-4, atol=1e-5)
    assert np.linalg.norm(expected) > 1e-2  # the comparison is not between two zeros


def test_the_gradient_points_uphill():
    """A step along the mean of 16 exp-mean gradient estimates raises the mean return of 400
    episodes (common random numbers for both points) and a step against it lowers it: fails on
    a sign error or a gradient taken of the wrong log-probabilities."""
    model = models.get("cartpole")
    est = UtilityEstimator(model.env, model.policy, 20, 20.0, 1.0, "exp-mean")
    theta = model.policy.init(jax.random.key(3))
    grads = jax.vmap(lambda k: est.with_gradient(k, theta)[1])(jax.random.split(jax.random.key(4), 16))
    direction = jnp.mean(grads, axis=0)
    direction = direction / jnp.linalg.norm(direction)

    def mean_return(th):
        return float(jnp.mean(rollout(model.env, model.policy, th, jax.random.key(5), 400).returns(1.0)))

    base = mean_return(theta)
    up, down = mean_return(theta + 0.3 * direction), mean_return(theta - 0.3 * direction)
    assert up > base + 2 and down < base - 2, (down, base, up)


def test_the_model_kernel_records_its_hyperparameters_and_checks_them():
    """``models.get(...).algorithm("langevin")``: the model's defaults (utility, correlation,
    N, T) in its record, max_drift 1 unless given; bad values and other kernels' options are
    errors naming them."""
    m = models.get("cartpole")
    alg = m.algorithm("langevin")
    h = alg.hyperparameters
    assert alg.kernel_name == "langevin" and h["max_drift"] == 1.0
    assert (h["utility"], h["correlation"], h["num_episodes"], h["temperature"]) == ("exp-mean", 0.9, 5, 2.0)
    state = alg.init(m.policy.init(jax.random.key(0)), jax.random.key(1))
    assert state.grad.shape == (m.policy.num_params,) and np.all(np.isfinite(np.asarray(state.grad)))
    new, info = jax.jit(alg.step)(jax.random.key(2), state)
    assert int(info.env_steps) > 0 and new.noise.shape == state.noise.shape
    for bad in (dict(max_drift=0.0), dict(max_drift="big"), dict(mu=0.5), dict(utility="max")):
        with pytest.raises(ValueError, match=next(iter(bad))):
            m.algorithm("langevin", **bad)
