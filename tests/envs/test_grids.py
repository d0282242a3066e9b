"""Cliff and gridworld: CliffWalking-v1 for every (cell, action); the paper's rules by table."""

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cameo_mcmc import envs


def step_all(env, cells, actions):
    f = jax.jit(jax.vmap(lambda s, a: env.step(jax.random.key(0), env.from_index(s), a)))
    return f(jnp.asarray(cells), jnp.asarray(actions))


def test_cliff_gymnasium_rewards_match_cliffwalking_for_every_cell_and_action():
    env = envs.make("cliff", rewards="gymnasium")
    g = gym.make("CliffWalking-v1").unwrapped
    g.reset(seed=0)
    cells, actions, want = [], [], []
    for s in range(48):
        for a in range(4):
            g.s = s
            want.append(g.step(a)[:3])
            cells.append(s)
            actions.append(a)
    _, state, reward, term, _ = step_all(env, cells, actions)
    np.testing.assert_array_equal(np.asarray(state.index), [w[0] for w in want])
    np.testing.assert_array_equal(np.asarray(reward), [w[1] for w in want])
    np.testing.assert_array_equal(np.asarray(term), [w[2] for w in want])
    assert env.start == g.start_state_index == 36


# The paper's gridworld, written out by hand: NEXT[s] = next cell for (up, right, down, left).
GRID_NEXT = [
    [0, 1, 4, 0], [1, 2, 5, 0], [2, 3, 6, 1], [3, 3, 7, 2],
    [0, 5, 8, 4], [1, 6, 9, 4], [2, 7, 10, 5], [3, 7, 11, 6],
    [4, 9, 12, 8], [5, 10, 13, 8], [6, 11, 14, 9], [7, 11, 15, 10],
    [8, 13, 12, 12], [9, 14, 13, 12], [10, 15, 14, 13], [11, 15, 15, 14],
]


def test_gridworld_against_hand_table():
    env = envs.make("gridworld")
    cells = np.repeat(np.arange(16), 4)
    actions = np.tile(np.arange(4), 16)
    _, state, reward, term, trunc = step_all(env, cells, actions)
    nxt = np.array(GRID_NEXT).reshape(-1)
    np.testing.assert_array_equal(np.asarray(state.index), nxt)
    want_r = np.where(nxt == 15, 10.0, np.where(nxt == 5, -10.0, -1.0))
    np.testing.assert_array_equal(np.asarray(reward), want_r)
    np.testing.assert_array_equal(np.asarray(term), (nxt == 15) | (nxt == 5))
    assert not np.asarray(trunc).any()


@pytest.mark.parametrize(
    "cell, action, nxt, reward, terminated",
    [
        (36, 0, 24, -1.0, False),  # start, up
        (36, 1, 37, -10.0, True),  # start, right: into the cliff (paper: -10, ends)
        (36, 3, 36, -1.0, False),  # off-grid left: stays, still costs a move
        (36, 2, 36, -1.0, False),  # off-grid down
        (35, 2, 47, 10.0, True),  # into the goal: +10, not -1 + 10
        (24, 2, 36, -1.0, False),
        (25, 2, 37, -10.0, True),
        (46 - 12, 2, 46, -10.0, True),
        (0, 0, 0, -1.0, False),
        (11, 1, 11, -1.0, False),
        (46, 1, 47, 10.0, True),
    ],
)
def test_cliff_paper_rewards(cell, action, nxt, reward, terminated):
    env = envs.make("cliff")
    _, state, r, term, _ = env.step(jax.random.key(0), env.from_index(cell), action)
    assert (int(state.index), float(r), bool(term)) == (nxt, reward, terminated)


def test_cliff_paper_geometry_matches_gymnasium_moves():
    """Same moves as CliffWalking-v1 wherever gymnasium does not teleport (off the cliff)."""
    env = envs.make("cliff")
    g = gym.make("CliffWalking-v1").unwrapped
    cells = np.repeat(np.arange(48), 4)
    actions = np.tile(np.arange(4), 48)
    _, state, _, _, _ = step_all(env, cells, actions)
    for s, a, got in zip(cells, actions, np.asarray(state.index)):
        (_, gs, gr, _), = g.P[int(s)][int(a)]
        if gr != -100:
            assert got == gs
        else:
            assert 37 <= got <= 46


def test_observations():
    env = envs.make("cliff")
    obs, state = env.reset(jax.random.key(0))
    assert obs.shape == (48,) and obs.dtype == jnp.float32 and float(obs[36]) == 1.0
    assert int(state.index) == 36 and env.obs_size == 48 and env.num_actions == 4
    assert env.max_steps == 100
    c = envs.make("gridworld", obs="coords")
    assert c.obs_size == 2
    np.testing.assert_allclose(c.observe(c.from_index(0)), [-1.0, -1.0])
    np.testing.assert_allclose(c.observe(c.from_index(15)), [1.0, 1.0])
    np.testing.assert_allclose(c.observe(c.from_index(6)), [-1 / 3, 1 / 3], atol=1e-6)
    assert envs.make("gridworld").max_steps == 50


def test_truncation_is_distinct_from_termination():
    env = envs.make("gridworld", max_steps=3)
    obs, state = env.reset(jax.random.key(0))
    flags = []
    for _ in range(3):
        obs, state, r, term, trunc = env.step(jax.random.key(0), state, 0)  # up: stays at 0
        flags.append((bool(term), bool(trunc)))
    assert flags == [(False, False), (False, False), (False, True)]


@pytest.mark.parametrize("name", ["cliff", "gridworld"])
def test_pit_restart_sends_back_to_start_with_the_paper_reward_and_goes_on(name):
    """pit="restart": -10 and back to the start, not terminal; every other transition as
    under "terminal". Fails if restart also terminated, kept the agent in the hazard, or
    changed the goal's reward or termination."""
    term_env = envs.make(name, pit="terminal")
    env = envs.make(name, pit="restart")
    cells = np.repeat(np.arange(env.num_cells), 4)
    actions = np.tile(np.arange(4), env.num_cells)
    _, s_t, r_t, d_t, _ = step_all(term_env, cells, actions)
    _, s_r, r_r, d_r, _ = step_all(env, cells, actions)
    into = np.isin(np.asarray(s_t.index), env.hazards)
    assert into.any()
    np.testing.assert_array_equal(np.asarray(r_r), np.asarray(r_t))  # same rewards, -10 included
    np.testing.assert_array_equal(np.asarray(s_r.index), np.where(into, env.start, np.asarray(s_t.index)))
    np.testing.assert_array_equal(np.asarray(d_r), np.asarray(d_t) & ~into)


def test_pit_restart_episode_reaches_the_goal_after_a_fall():
    """A fall costs -10 and a new walk from the start: the same episode can still end on the
    goal (return = -10 for the fall + the full path)."""
    env = envs.make("cliff", pit="restart")
    path = [1] + [0] + [1] * 11 + [2]  # right into the cliff, then up, 11 right, down
    _, state = env.reset(jax.random.key(0))
    total, done = 0.0, False
    for a in path:
        _, state, r, term, _ = env.step(jax.random.key(0), state, a)
        total += float(r)
        done = bool(term)
    assert done and int(state.index) == env.goal
    assert total == -10 + (-2)


def test_pit_option_validation():
    with pytest.raises(ValueError, match="pit must be one of"):
        envs.make("gridworld", pit="bounce")
    with pytest.raises(ValueError, match="restarts"):
        envs.make("cliff", rewards="gymnasium", pit="terminal")
    assert envs.make("cliff", rewards="gymnasium").pit == "restart"
    assert envs.make("cliff").pit == "terminal"


@pytest.mark.parametrize("name,obs", [("cliff", "coords"), ("cliff", "onehot"), ("gridworld", "coords")])
def test_index_from_obs_in_numpy_and_jax_gives_every_cell_back(name, obs):
    """``index_from_obs`` on numpy input (the reports) and on JAX input (inside the kernels) is
    the inverse of ``observe`` for every cell, as int32 in both. Fails if the numpy branch
    returns floats (a report's ``bincount`` and ``isin`` of the hazards read it) or another
    cell than the JAX branch."""
    env = envs.make(name, obs=obs)
    cells = jnp.arange(env.num_cells, dtype=jnp.int32)
    observed = jax.vmap(lambda c: env.observe(env.from_index(c)))(cells)
    from_jax, from_numpy = env.index_from_obs(observed), env.index_from_obs(np.asarray(observed))
    assert isinstance(from_numpy, np.ndarray) and from_numpy.dtype == np.int32
    np.testing.assert_array_equal(np.asarray(from_jax), np.arange(env.num_cells))
    np.testing.assert_array_equal(from_numpy, np.arange(env.num_cells))
