"""The priors: the paper's box, its wider versions, normal, flat and numpyro distributions."""

import jax
import jax.numpy as jnp
import numpy as np
import numpyro.distributions as dist
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.kernels.priors import as_log_prior


def test_box_prior():
    """The paper's box: -(1/D) sum over |theta_j| > 1 of (theta_j^2 - 1)^2, zero inside; a
    missing 1/D or a square in the wrong place fails the hand-computed value."""
    th = jnp.array([0.5, -1.0, 2.0, -3.0])
    want = -((4 - 1) ** 2 + (9 - 1) ** 2) / 4
    np.testing.assert_allclose(cm.box_log_prior(th), want)
    assert float(cm.box_log_prior(jnp.full(10, 0.99))) == 0.0  # flat inside the box


def test_numpyro_prior():
    """A numpyro distribution is a prior: its log_prob summed over theta, and a chain samples
    under it (fails if the event shape were summed twice or ignored)."""
    m = models.get("gridworld", prior=dist.Normal(0.0, 2.0))
    th = m.policy.init(jax.random.key(0))
    np.testing.assert_allclose(m.log_prior(th), dist.Normal(0.0, 2.0).log_prob(th).sum(), rtol=1e-6)
    alg = cm.mcwm(m, num_episodes=2)
    res = cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=5, progress=False)
    assert np.isfinite(np.asarray(res.infos.proposal_log_prior)).all()


def test_wider_box_and_normal_priors():
    """"box:a" is the paper's formula on [-a, a]; "normal:s" is N(0, s^2) up to a constant.
    Fails if the width were ignored (box:3 == box) or the scale squared twice."""
    th = jnp.array([0.5, -2.0, 4.0, -3.0])
    np.testing.assert_allclose(models.get("cliff", prior="box:3").log_prior(th), -((16 - 9) ** 2) / 4)
    np.testing.assert_allclose(models.get("cliff", prior="box:1").log_prior(th), cm.box_log_prior(th))
    lp = models.get("cliff", prior="normal:2").log_prior
    np.testing.assert_allclose(lp(th) - lp(jnp.zeros(4)), dist.Normal(0, 2).log_prob(th).sum()
                               - dist.Normal(0, 2).log_prob(jnp.zeros(4)).sum(), rtol=1e-6)
    for bad in ("box:0", "box:x", "normal:-1"):
        with pytest.raises(ValueError, match="prior"):
            models.get("cliff", prior=bad)


def test_flat_prior_is_zero_everywhere_and_bad_specs_are_refused():
    """"flat" is 0 for any theta (a flat prior that leaked the box's penalty would not be);
    specs that are neither a name, a distribution nor a callable are a ValueError."""
    lp = as_log_prior("flat")
    assert float(lp(jnp.array([100.0, -50.0]))) == 0.0
    for bad in ("uniform", 3.0, "normal:x"):
        with pytest.raises(ValueError, match="prior"):
            as_log_prior(bad)
