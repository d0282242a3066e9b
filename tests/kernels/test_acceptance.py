"""The MH acceptance step every kernel shares (``kernels.acceptance.metropolis_hastings``)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cameo_mcmc.kernels.acceptance import metropolis_hastings

KEYS = jax.random.split(jax.random.key(0), 20_000)


def _accept_rate(new_est, new_prior, est, prior):
    step = jax.vmap(lambda k: metropolis_hastings(k, new_est, new_prior, est, prior, 0.0, 1.0))
    kept, accepted, p, nonfinite = step(KEYS)
    np.testing.assert_array_equal(np.asarray(kept), np.asarray(accepted, np.float32))  # proposed where accepted
    return float(np.mean(accepted)), float(p[0]), bool(nonfinite[0])


@pytest.mark.parametrize("log_ratio", [np.log(0.3), np.log(0.05), -3.0])
def test_accepts_with_probability_min_one_ratio(log_ratio):
    """The acceptance frequency over 20,000 keys is exp(log ratio) within 4 binomial sd, with
    the ratio split between estimate and prior: fails on an inverted test (accept when
    u > alpha), a ratio with a term's sign flipped, or the prior left out."""
    rate, p, nonfinite = _accept_rate(jnp.float32(1.0 + log_ratio / 2), jnp.float32(log_ratio / 2 - 0.5),
                                      jnp.float32(1.0), jnp.float32(-0.5))
    want = np.exp(log_ratio)
    assert abs(rate - want) < 4 * np.sqrt(want * (1 - want) / len(KEYS)), (rate, want)
    np.testing.assert_allclose(p, want, rtol=1e-5)
    assert not nonfinite


def test_uphill_moves_are_always_accepted():
    rate, p, _ = _accept_rate(jnp.float32(2.0), jnp.float32(0.0), jnp.float32(1.0), jnp.float32(0.0))
    assert rate == 1.0 and p == 1.0


@pytest.mark.parametrize("new_est, new_prior", [(np.nan, 0.0), (np.inf, 0.0), (-np.inf, 0.0),
                                                 (1.0, np.nan), (1.0, np.inf)])
def test_a_nonfinite_proposal_is_rejected_and_counted(new_est, new_prior):
    """NaN or +-inf estimates, NaN or +inf priors: never accepted (an +inf estimate would
    otherwise be accepted forever after), and flagged."""
    rate, p, nonfinite = _accept_rate(jnp.float32(new_est), jnp.float32(new_prior), jnp.float32(0.0),
                                      jnp.float32(0.0))
    assert rate == 0.0 and p == 0.0 and nonfinite


def test_outside_the_prior_support_is_an_ordinary_rejection():
    """A proposal with log-prior -inf is rejected but is not a non-finite *estimate*: it is
    not counted as one (the count is of estimator failures)."""
    rate, p, nonfinite = _accept_rate(jnp.float32(5.0), jnp.float32(-np.inf), jnp.float32(0.0), jnp.float32(0.0))
    assert rate == 0.0 and p == 0.0 and not nonfinite
