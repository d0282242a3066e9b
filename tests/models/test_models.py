import jax
import jax.numpy as jnp
import numpy as np
import numpyro.distributions as dist
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.controllers import cartpole_balancer


@pytest.mark.parametrize("name", models.NAMES)
def test_models_have_what_the_kernels_need(name):
    m = models.get(name)
    assert m.env.name == name
    assert m.policy.hidden == (8,) and m.policy.obs_size == m.env.obs_size
    d = m.defaults
    assert d["num_episodes"] == 20 and d["sigma"] > 0 and d["temperature"] > 0
    assert 0 < d["gamma"] <= 1
    assert d["num_steps"] == {"cartpole": 200, "acrobot": 500}.get(name, d["num_steps"])


def test_solved_thresholds():
    assert models.get("cartpole").solved_threshold == 475
    assert models.get("acrobot").solved_threshold == -100
    # Cliff: 13 moves (up, 11 right, down) -> 12 * -1 + 10 = -2; one move worse: -3.
    assert models.get("cliff").solved_threshold == -3
    # Gridworld: 6 moves -> 5 * -1 + 10 = 5; within one move: 4.
    assert models.get("gridworld").solved_threshold == 4
    assert models.get("cliff", rewards="gymnasium").solved_threshold == -14


def test_solved_on_a_balancing_policy():
    m = models.get("cartpole")
    theta = cartpole_balancer(m.policy, gain=2.0)
    returns = m.evaluate(theta, jax.random.key(0), 50)
    assert bool(m.solved(returns))
    assert not bool(m.solved(m.evaluate(m.policy.init(jax.random.key(1)), jax.random.key(0), 50)))


def test_box_prior():
    th = jnp.array([0.5, -1.0, 2.0, -3.0])
    want = -((4 - 1) ** 2 + (9 - 1) ** 2) / 4
    np.testing.assert_allclose(cm.box_log_prior(th), want)
    assert float(cm.box_log_prior(jnp.full(10, 0.99))) == 0.0  # flat inside the box


def test_numpyro_prior():
    m = models.get("gridworld", prior=dist.Normal(0.0, 2.0))
    th = m.policy.init(jax.random.key(0))
    np.testing.assert_allclose(m.log_prior(th), dist.Normal(0.0, 2.0).log_prob(th).sum(), rtol=1e-6)
    alg = cm.mcwm(m, num_episodes=2)
    res = cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=5, progress=False)
    assert np.isfinite(np.asarray(res.infos.proposal_log_prior)).all()


def test_bad_input():
    with pytest.raises(ValueError, match="name must be one of"):
        models.get("nope")
    with pytest.raises(ValueError, match="prior"):
        models.get("cliff", prior="wide")
