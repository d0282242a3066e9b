"""Pendulum-v1 and MountainCarContinuous-v0: ours and gymnax's (through the adapter) against
gymnasium's own transitions, from the same float32 states and actions (re-synced every step)."""

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cameo_mcmc import envs

TOL = 1e-4
N = 3000


def gym_transitions(env_id, draw_state, rng, n=N):
    """(state, action, obs, reward, terminated) from gymnasium itself, each from a drawn state."""
    g = gym.make(env_id).unwrapped
    g.reset(seed=0)
    rows = []
    for _ in range(n):
        s, a = draw_state(rng)
        g.state = s.astype(np.float32).astype(g.state.dtype)
        obs, r, term, _, _ = g.step(a)
        rows.append((s.astype(np.float32), a, np.asarray(obs, np.float32), float(r), bool(term)))
    return rows


def pendulum_state(rng):
    s = np.array([rng.uniform(-3 * np.pi, 3 * np.pi), rng.uniform(-8, 8)])
    return s, np.array([rng.uniform(-3, 3)], np.float32)  # torques past +-2: the clip


def car_state(rng):
    x = rng.uniform(-1.2, 0.6) if rng.random() < 0.8 else rng.uniform(-1.2, -1.1)  # the left wall too
    s = np.array([x, rng.uniform(-0.07, 0.07)])
    return s, np.array([rng.uniform(-1.5, 1.5)], np.float32)


def _step_all(env, states, actions, make_state):
    step = jax.jit(jax.vmap(lambda s, a: env.step(jax.random.key(0), make_state(s), a)))
    return step(jnp.asarray(states), jnp.asarray(actions))


def _check(rows, obs, reward, term, ok=None):
    want_obs = np.stack([r[2] for r in rows])
    ok = np.ones(len(rows), bool) if ok is None else ok
    assert ok.sum() >= 2000
    assert obs.dtype == jnp.float32 and reward.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(obs)[ok], want_obs[ok], atol=TOL, rtol=0)
    np.testing.assert_allclose(np.asarray(reward)[ok], np.array([r[3] for r in rows])[ok], atol=TOL, rtol=1e-5)
    np.testing.assert_array_equal(np.asarray(term)[ok], np.array([r[4] for r in rows])[ok])


@pytest.fixture(scope="module")
def pendulum_rows():
    return gym_transitions("Pendulum-v1", pendulum_state, np.random.default_rng(0))


@pytest.fixture(scope="module")
def car_rows():
    rows = gym_transitions("MountainCarContinuous-v0", car_state, np.random.default_rng(1))
    # ill-conditioned states left out: a next state within 1e-6 of the flag's thresholds
    return [r for r in rows if abs(r[2][0] - 0.45) > 1e-6 and not (r[2][0] >= 0.45 and abs(r[2][1]) < 1e-7)]


def test_pendulum_matches_gymnasium(pendulum_rows):
    env = envs.make("pendulum")
    S = np.stack([r[0] for r in pendulum_rows])
    A = np.stack([r[1] for r in pendulum_rows])
    obs, state, reward, term, trunc = _step_all(env, S, A, env.from_physics)
    _check(pendulum_rows, obs, reward, term)
    assert not np.asarray(term).any() and not np.asarray(trunc).any()
    np.testing.assert_allclose(np.asarray(env.observe(env.from_physics(S[0]))), np.asarray(
        [np.cos(S[0, 0]), np.sin(S[0, 0]), S[0, 1]], np.float32), atol=1e-6)


def test_mountain_car_matches_gymnasium(car_rows):
    """Fails on gymnax's rule (a leftward velocity zeroed at the goal instead of at the left
    wall), a reward on the clipped action, or a flag read before the velocity's reset."""
    env = envs.make("mountaincar-continuous")
    S = np.stack([r[0] for r in car_rows])
    A = np.stack([r[1] for r in car_rows])
    obs, state, reward, term, trunc = _step_all(env, S, A, env.from_physics)
    _check(car_rows, obs, reward, term)
    assert np.asarray(term).sum() >= 10  # the flag's transitions are among them
    wall = (S[:, 0] < -1.1)
    assert (np.asarray(obs)[wall, 1] == 0).sum() >= 10  # and the left wall's


def test_horizons_and_resets_follow_gymnasium():
    for name, gid in (("pendulum", "Pendulum-v1"), ("mountaincar-continuous", "MountainCarContinuous-v0")):
        env = envs.make(name)
        assert env.max_steps == gym.spec(gid).max_episode_steps
        space = gym.make(gid).action_space
        assert env.continuous and env.action_size == 1 and env.num_actions == 0
        assert (env.action_low, env.action_high) == (tuple(map(float, space.low)), tuple(map(float, space.high)))
        obs, _ = jax.vmap(env.reset)(jax.random.split(jax.random.key(0), 2000))
        obs = np.asarray(obs)
        if name == "pendulum":
            th = np.arctan2(obs[:, 1], obs[:, 0])
            assert np.abs(th).max() > 3.0 and np.abs(obs[:, 2]).max() <= 1.0 and np.abs(obs[:, 2]).max() > 0.95
        else:
            assert obs[:, 0].min() >= -0.6 and obs[:, 0].max() < -0.4 and (obs[:, 1] == 0).all()
            assert obs[:, 0].min() < -0.59 and obs[:, 0].max() > -0.41


@pytest.mark.parametrize("name", ["pendulum", "mountaincar-continuous"])
def test_reset_from_uniforms_is_the_reset_from_a_key_that_draws_them(name):
    """The correlated kernel's common resets: fails on a wrong bound or offset."""
    env = envs.make(name)
    from_u = jax.jit(lambda k: env.reset_from_uniforms(jax.random.uniform(k, (env.reset_uniforms,)))[0])
    from_key = jax.jit(lambda k: env.reset(k)[0])
    for k in jax.random.split(jax.random.key(3), 20):
        np.testing.assert_array_equal(np.asarray(from_u(k)), np.asarray(from_key(k)))


@pytest.mark.parametrize("name", ["pendulum", "mountaincar-continuous"])
def test_bad_continuous_actions_are_one_line_errors(name):
    env = envs.make(name)
    _, state = env.reset(jax.random.key(0))
    for bad in (np.array([np.nan], np.float32), np.array([np.inf], np.float32), np.zeros(2, np.float32)):
        with pytest.raises(ValueError, match="finite real"):
            env.step(jax.random.key(0), state, bad)


gymnax = pytest.importorskip("gymnax")


def _gymnax_pendulum_state(env, s):
    _, st = env.reset(jax.random.key(0))
    return st.replace(theta=s[0], theta_dot=s[1], time=0)


def _gymnax_car_state(env, s):
    _, st = env.reset(jax.random.key(0))
    return st.replace(position=s[0], velocity=s[1], time=0)


def test_gymnax_pendulum_through_the_adapter_matches_gymnasium(pendulum_rows):
    """A third implementation of the same behaviour: gymnax's Pendulum-v1, a Box action space
    through our adapter."""
    env = envs.make("gymnax:Pendulum-v1")
    assert env.continuous and env.action_low == (-2.0,) and env.action_high == (2.0,) and env.max_steps == 200
    S = np.stack([r[0] for r in pendulum_rows])
    A = np.stack([r[1] for r in pendulum_rows])
    obs, state, reward, term, trunc = _step_all(env, S, A, lambda s: _gymnax_pendulum_state(env, s))
    _check(pendulum_rows, obs, reward, term)


def test_gymnax_mountain_car_differs_from_gymnasium_only_at_the_left_wall(car_rows):
    """gymnax's MountainCarContinuous-v0 equals gymnasium's except where the car hits the left
    wall moving left (gymnasium stops it there, gymnax does not) and past the goal moving left
    (gymnax zeroes that velocity: its ``velocity * (1 - (position >= goal) * (velocity < 0))``).
    Pinned here, so a fix upstream shows; our own port (``envs.make("mountaincar-continuous")``)
    follows gymnasium."""
    env = envs.make("gymnax:MountainCarContinuous-v0")
    assert env.continuous and env.max_steps == 999
    S = np.stack([r[0] for r in car_rows])
    A = np.stack([r[1] for r in car_rows])
    obs, state, reward, term, trunc = _step_all(env, S, A, lambda s: _gymnax_car_state(env, s))
    want = np.stack([r[2] for r in car_rows])
    at_wall = (want[:, 0] <= -1.2 + 1e-6) & (np.asarray(obs)[:, 1] < 0)  # gymnasium stops, gymnax does not
    past_goal = (want[:, 0] >= 0.45) & (want[:, 1] < 0)  # gymnax stops, gymnasium does not
    assert at_wall.sum() >= 10 and past_goal.sum() >= 10
    differs = at_wall | past_goal
    _check(car_rows, obs, reward, term, ok=~differs)
    assert (np.abs(np.asarray(obs)[differs, 1] - want[differs, 1]) > 1e-4).all()
