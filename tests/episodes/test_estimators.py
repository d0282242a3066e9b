import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import logsumexp

from cameo_mcmc import log_mean_exp_utility


def test_no_overflow_for_large_returns_and_small_temperature():
    returns = jnp.array([500.0, 499.0, 480.0, 12.0], jnp.float32)
    got = float(log_mean_exp_utility(returns, 0.01))
    want = logsumexp(np.array([500.0, 499.0, 480.0, 12.0]) / 0.01) - np.log(4)
    assert np.isfinite(got)
    np.testing.assert_allclose(got, want, rtol=1e-6)
    np.testing.assert_allclose(got, 50000.0 - np.log(4), rtol=1e-6)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-1000, 1000, width=32), min_size=1, max_size=40),
    st.floats(0.005, 100.0),
)
def test_log_mean_exp_is_exact_and_finite(returns, temperature):
    r = np.asarray(returns, np.float32)
    got = float(log_mean_exp_utility(jnp.asarray(r), temperature))
    want = logsumexp(r.astype(np.float64) / temperature) - np.log(len(r))
    assert np.isfinite(got)
    np.testing.assert_allclose(got, want, rtol=2e-6, atol=1e-5)


def test_exp_mean_estimates_the_nth_power_of_the_paper_target_at_n_t():
    """``utility="exp-mean"``: U_N = exp(mean_i G_i / T) is unbiased for
    E[exp(G / (N T))]^N (the documented target). Checked on cartpole episodes of one policy:
    the mean of 4,000 estimates (N = 3, T = 20) against the power from 12,000 single episodes,
    within 4 Monte-Carlo standard errors. Fails on the sum of the returns in place of the mean
    (that estimates E[exp(G / T)]^N), or on the paper's log-mean-exp left in."""
    import jax

    from cameo_mcmc import models
    from cameo_mcmc.episodes.estimators import UtilityEstimator

    m = models.get("cartpole")
    theta = m.policy.init(jax.random.key(3))
    n, t, reps = 3, 20.0, 4000
    est = UtilityEstimator(m.env, m.policy, n, t, 1.0, "exp-mean")
    log_u, _ = jax.jit(jax.vmap(lambda k: est(k, theta)))(jax.random.split(jax.random.key(0), reps))
    u = np.exp(np.asarray(log_u, np.float64))
    single = UtilityEstimator(m.env, m.policy, n * reps, n * t, 1.0)
    g = np.asarray(jax.jit(lambda k: single.estimate(k, theta)[1].returns(1.0))(jax.random.key(1)), np.float64)
    e = np.exp(g / (n * t))
    want, want_se = e.mean() ** n, n * e.mean() ** (n - 1) * e.std() / np.sqrt(len(e))  # delta method
    se = np.hypot(u.std() / np.sqrt(reps), want_se)
    assert abs(u.mean() - want) < 4 * se, (u.mean(), want, se)
    assert g.std() > 1.0  # the returns vary: the test can tell the utilities apart


def test_the_utilities_differ_where_documented():
    """exp-mean is the mean of G / T; mean-exp the log-mean-exp, and larger (Jensen)."""
    from cameo_mcmc.episodes.estimators import log_utility

    g = jnp.array([10.0, 30.0, 500.0])
    np.testing.assert_allclose(float(log_utility(g, 5.0, "exp-mean")), 540.0 / 15.0, rtol=1e-6)
    assert float(log_utility(g, 5.0)) > float(log_utility(g, 5.0, "exp-mean"))


@pytest.mark.parametrize("name", ["cartpole", "acrobot"])
def test_common_resets_make_the_correlated_estimate_a_function_of_theta_and_the_noise(name):
    """With ``common_resets`` the correlated estimate does not depend on the step's key (the
    resets come from the noise; the dynamics are deterministic); without it, it does. Fails if
    the resets still drew from the key, which leaves the noise the correlation cannot remove."""
    from cameo_mcmc import models
    from cameo_mcmc.episodes.estimators import UtilityEstimator

    m = models.get(name)
    est = UtilityEstimator(m.env, m.policy, 5, 2.0, 1.0, "exp-mean", common_resets=True)
    assert est.noise_shape == (5, m.env.max_steps + 4)
    theta = m.policy.init(jax.random.key(0))
    noise = jax.random.normal(jax.random.key(1), est.noise_shape)
    a = [float(est.correlated(jax.random.key(k), theta, noise)[1].mean_return) for k in range(4)]
    assert len(set(a)) == 1, a
    if name == "acrobot":
        return  # its prior-draw policies time out at -500 whatever the reset: nothing to compare
    plain = est._replace(common_resets=False)
    b = [float(plain.correlated(jax.random.key(k), theta, noise[:, :m.env.max_steps])[1].mean_return)
         for k in range(4)]
    assert len(set(b)) > 1, b
