import jax.numpy as jnp
import numpy as np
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
