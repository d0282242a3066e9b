import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import envs


def test_sizes_and_names():
    p = cm.MLPPolicy.for_env(envs.make("cartpole"))
    assert p.layer_sizes == (4, 8, 2)
    assert p.num_params == 4 * 8 + 8 + 8 * 2 + 2 == len(p.param_names())
    assert p.param_names()[0] == "W1[0,0]" and p.param_names()[-1] == "b2[1]"


def test_init_is_normal_with_sigma():
    p = cm.MLPPolicy.for_env(envs.make("acrobot"), init_scale=0.3)
    th = jax.vmap(p.init)(jax.random.split(jax.random.key(0), 2000))
    assert th.shape == (2000, p.num_params) and th.dtype == jnp.float32
    assert abs(float(th.mean())) < 0.01 and abs(float(th.std()) - 0.3) < 0.01


def test_forward_matches_numpy_and_log_probs_normalise():
    p = cm.MLPPolicy.for_env(envs.make("acrobot"), hidden=(8, 5))
    th = p.init(jax.random.key(1))
    obs = jax.random.normal(jax.random.key(2), (10, 6))
    np.testing.assert_allclose(p.logits(th, obs), p.numpy_logits(np.asarray(th), np.asarray(obs)),
                               rtol=1e-5, atol=1e-5)
    # Manual forward pass from the documented layout.
    th_np, o = np.asarray(th, np.float64), np.asarray(obs, np.float64)
    W1 = th_np[:48].reshape(6, 8)
    b1 = th_np[48:56]
    W2 = th_np[56:96].reshape(8, 5)
    b2 = th_np[96:101]
    W3 = th_np[101:116].reshape(5, 3)
    b3 = th_np[116:119]
    h = np.maximum(np.maximum(o @ W1 + b1, 0) @ W2 + b2, 0)
    np.testing.assert_allclose(p.logits(th, obs), h @ W3 + b3, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(jnp.exp(p.log_probs(th, obs)).sum(-1), 1.0, rtol=1e-6)
    a = jnp.array([0, 1, 2, 0, 1, 2, 0, 1, 2, 0])
    np.testing.assert_allclose(p.log_prob(th, obs, a), p.log_probs(th, obs)[jnp.arange(10), a])


def test_bad_settings():
    with pytest.raises(ValueError, match="init_scale"):
        cm.MLPPolicy(4, 2, init_scale=0.0)
    with pytest.raises(ValueError, match="hidden"):
        cm.MLPPolicy(4, 2, hidden=(0,))
