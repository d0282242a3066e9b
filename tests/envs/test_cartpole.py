"""CartPole equals gymnasium's CartPole-v1, transition for transition (re-synced every step)."""

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cameo_mcmc import envs

TOL = 1e-4
THRESH_EPS = 1e-5  # float32 vs float64 can disagree on a flag this close to a threshold


def collect(rng, n_states):
    """(state, action, gymnasium's next obs, reward, terminated) from gymnasium itself."""
    g = gym.make("CartPole-v1").unwrapped
    rows = []
    while len(rows) < n_states:
        if rng.random() < 0.5:  # default resets
            g.reset(seed=int(rng.integers(2**31)))
        else:  # edge states: anywhere inside the thresholds, fast velocities
            g.reset(seed=int(rng.integers(2**31)))
            g.state = np.array(
                [rng.uniform(-2.4, 2.4), rng.uniform(-3, 3), rng.uniform(-0.2094, 0.2094),
                 rng.uniform(-3.5, 3.5)], np.float32).astype(np.float64)
        for _ in range(500):
            s = np.asarray(g.state, np.float32)
            g.state = s.astype(np.float64)  # re-sync: both start from the same float32 state
            a = int(rng.integers(2))
            obs, r, term, trunc, _ = g.step(a)
            rows.append((s, a, obs, r, term))
            if term:
                break
    return rows


@pytest.fixture(scope="module")
def transitions():
    return collect(np.random.default_rng(0), 4000)


def test_matches_gymnasium_step_for_step(transitions):
    env = envs.make("cartpole")
    S = np.stack([r[0] for r in transitions])
    A = np.array([r[1] for r in transitions])
    step = jax.jit(jax.vmap(lambda s, a: env.step(jax.random.key(0), env.from_physics(s), a)))
    obs, state, reward, term, trunc = step(S, A)
    want_obs = np.stack([r[2] for r in transitions])
    assert obs.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(obs), want_obs, atol=TOL, rtol=0)
    np.testing.assert_array_equal(np.asarray(reward), np.array([r[3] for r in transitions]))
    np.testing.assert_array_equal(np.asarray(state.physics), np.asarray(obs))
    # Flags: identical except where the next state sits within 1e-5 of a threshold.
    want_term = np.array([r[4] for r in transitions])
    margin = np.minimum(np.abs(np.abs(want_obs[:, 0]) - 2.4),
                        np.abs(np.abs(want_obs[:, 2]) - 12 * 2 * np.pi / 360))
    ambiguous = margin < THRESH_EPS
    assert ambiguous.sum() <= 2
    np.testing.assert_array_equal(np.asarray(term)[~ambiguous], want_term[~ambiguous])
    assert want_term.sum() > 100, "the sample must contain many terminations"
    assert not np.asarray(trunc).any()


@pytest.mark.parametrize(
    "state, action",
    [
        ([2.399, 1.0, 0.0, 0.0], 1),  # crosses x > 2.4
        ([-2.399, -1.0, 0.0, 0.0], 0),  # crosses x < -2.4
        ([2.3, 0.1, 0.0, 0.0], 1),  # stays inside
        ([0.0, 0.0, 0.2090, 0.5], 1),  # crosses theta > 12 degrees
        ([0.0, 0.0, -0.2090, -0.5], 0),
        ([0.0, 0.0, 0.2, -0.1], 0),  # inside
    ],
)
def test_threshold_edges(state, action):
    env = envs.make("cartpole")
    g = gym.make("CartPole-v1").unwrapped
    g.reset(seed=0)
    g.state = np.asarray(state, np.float32).astype(np.float64)
    want = g.step(action)
    obs, _, reward, term, trunc = env.step(jax.random.key(0), env.from_physics(state), action)
    np.testing.assert_allclose(obs, want[0], atol=TOL)
    assert float(reward) == want[1]
    assert bool(term) == want[2]


def test_reset_distribution_and_truncation():
    env = envs.make("cartpole")
    obs, state = jax.vmap(env.reset)(jax.random.split(jax.random.key(0), 4000))
    assert obs.dtype == jnp.float32 and obs.shape == (4000, 4)
    assert float(obs.min()) >= -0.05 and float(obs.max()) <= 0.05
    assert abs(float(obs.mean())) < 0.003  # uniform(-0.05, 0.05), sd/sqrt(n) ~ 0.0005
    late = env.from_physics(obs[0])._replace(time=jnp.int32(499))
    _, s2, _, _, trunc = env.step(jax.random.key(0), late, 0)
    assert bool(trunc) and int(s2.time) == 500
