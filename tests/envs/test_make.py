"""make(), purity and bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cameo_mcmc import envs


@pytest.mark.parametrize("name", envs.NAMES)
def test_pure_jit_vmap_float32(name):
    env = envs.make(name)
    keys = jax.random.split(jax.random.key(0), 8)
    obs, state = jax.jit(jax.vmap(env.reset))(keys)
    assert obs.shape == (8, env.obs_size) and obs.dtype == jnp.float32
    if env.continuous:
        actions = jnp.linspace(-3.0, 3.0, 8)[:, None] * jnp.ones(env.action_size)
    else:
        actions = jnp.arange(8) % env.num_actions
    step = jax.jit(jax.vmap(env.step))
    out1 = step(keys, state, actions)
    out2 = step(keys, state, actions)
    for a, b in zip(jax.tree.leaves(out1), jax.tree.leaves(out2)):
        np.testing.assert_array_equal(a, b)  # same inputs, same outputs: no hidden state
    obs2, _, reward, term, trunc = out1
    assert obs2.dtype == jnp.float32 and reward.dtype == jnp.float32
    assert term.dtype == jnp.bool_ and trunc.dtype == jnp.bool_


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(ValueError, match="cartpole.*acrobot.*cliff.*gridworld"):
        envs.make("nope")


@pytest.mark.parametrize("name", [n for n in envs.NAMES if not envs.make(n).continuous])
def test_action_out_of_range(name):
    env = envs.make(name)
    _, state = env.reset(jax.random.key(0))
    with pytest.raises(ValueError, match=r"action must be in \[0, "):
        env.step(jax.random.key(0), state, env.num_actions)
    with pytest.raises(ValueError, match="action"):
        env.step(jax.random.key(0), state, -1)


def test_bad_options():
    with pytest.raises(ValueError, match="rewards"):
        envs.make("gridworld", rewards="gymnasium")
    with pytest.raises(ValueError, match="obs"):
        envs.make("cliff", obs="pixels")
    with pytest.raises(ValueError, match="max_steps"):
        envs.make("cartpole", max_steps=0)
    with pytest.raises(ValueError, match="bad keyword"):
        envs.make("cartpole", colour="red")


def test_physics_round_trip():
    for name in ("cartpole", "acrobot"):
        env = envs.make(name)
        x = np.array([0.1, -0.2, 0.03, 0.4], np.float32)
        np.testing.assert_array_equal(env.from_physics(x).physics, x)
    g = envs.make("cliff")
    assert int(g.from_index(17).index) == 17


@pytest.mark.parametrize("name", ["cartpole", "acrobot", "cliff", "gridworld"])
def test_reset_from_uniforms_is_the_reset_from_a_key_that_draws_them(name):
    """``reset_from_uniforms(uniform(key, (R,)))`` is ``reset(key)`` bit for bit (under jit, as
    rollouts run): fails on a wrong bound or offset, which would shift the correlated kernel's
    start states away from gymnasium's law. Grids have deterministic resets (R = 0)."""
    env = envs.make(name)
    from_u = jax.jit(lambda k: env.reset_from_uniforms(jax.random.uniform(k, (env.reset_uniforms,)))[0])
    from_key = jax.jit(lambda k: env.reset(k)[0])
    for k in jax.random.split(jax.random.key(3), 20):
        np.testing.assert_array_equal(np.asarray(from_u(k)), np.asarray(from_key(k)))
    assert env.reset_uniforms == (4 if name in ("cartpole", "acrobot") else 0)
