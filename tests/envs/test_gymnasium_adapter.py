"""Any gymnasium id through the same rollout interface, run on the host."""

import jax
import numpy as np
import pytest
from scipy import stats

import cameo_mcmc as cm
from cameo_mcmc.episodes.controllers import cartpole_balancer
from cameo_mcmc import envs


def test_cartpole_returns_agree_with_the_jax_env():
    jenv = envs.make("cartpole")
    henv = envs.make("gymnasium:CartPole-v1")
    assert (henv.obs_size, henv.num_actions, henv.max_steps) == (4, 2, 500)
    policy = cm.MLPPolicy.for_env(jenv)
    theta = cartpole_balancer(policy, gain=0.25)
    ra = np.asarray(cm.rollout(jenv, policy, theta, jax.random.key(0), 300).returns())
    trh = cm.rollout(henv, policy, theta, jax.random.key(1), 300)
    rb = np.asarray(trh.returns())
    assert 20 < ra.mean() < 480, "the test policy must give varied episode lengths"
    assert stats.ks_2samp(ra, rb).pvalue > 1e-3
    # Same interface and invariants as the JAX path.
    mask = np.asarray(trh.mask)
    np.testing.assert_array_equal(mask, np.arange(500)[None] < np.asarray(trh.lengths)[:, None])
    lp = policy.log_prob(theta, trh.obs[:, 0], trh.actions[:, 0])
    np.testing.assert_allclose(lp, trh.log_probs[:, 0], atol=1e-5)


def test_same_key_same_episodes_and_vmap():
    env = envs.make("gymnasium:MountainCar-v0")
    policy = cm.MLPPolicy.for_env(env)
    thetas = jax.vmap(policy.init)(jax.random.split(jax.random.key(0), 2))
    keys = jax.random.split(jax.random.key(1), 2)
    run = jax.jit(jax.vmap(lambda th, k: cm.rollout(env, policy, th, k, 2)))
    a, b = run(thetas, keys), run(thetas, keys)
    np.testing.assert_array_equal(a.obs, b.obs)
    assert a.obs.shape == (2, 2, 200, 2) and bool(a.truncated.all())
    np.testing.assert_array_equal(np.asarray(a.returns()), -200.0)


def test_bad_ids():
    with pytest.raises(ValueError, match="unknown gymnasium id"):
        envs.make("gymnasium:NoSuchEnv-v9")
    with pytest.raises(ValueError, match="Discrete"):
        envs.make("gymnasium:Pendulum-v1")
