"""The novelty estimators against independent references: a plain numpy count of the same
episodes, SimHash's sign patterns, RND's error falling with visits."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc.episodes import novelty as nv


def learn(est, state, key, traj):
    """``update`` with the summaries of the points of ``traj`` ``[P, N, H]``."""
    return est.update(state, key, jax.vmap(lambda t: est.summary(state, t))(traj))


def score(est, state, traj):
    """``bonus`` of one point's episodes ``[N, H]``."""
    return est.bonus(state, est.summary(state, traj))


def _episodes(name, points, n, seed=0, **env_kwargs):
    env = cm.envs.make(name, **env_kwargs)
    policy = cm.MLPPolicy.for_env(env, init_scale=2.0)
    thetas = jax.vmap(policy.init)(jax.random.split(jax.random.key(seed), points))
    keys = jax.random.split(jax.random.key(seed + 1), points)
    return env, jax.vmap(lambda th, k: cm.rollout(env, policy, th, k, n))(thetas, keys)


def _numpy_cells(env, traj, p):
    """The cells point p's episodes visited, read off gymnasium's numbering in plain numpy."""
    obs, mask, final = (np.asarray(x[p]) for x in (traj.obs, traj.mask, traj.final_obs))
    rows = np.rint((obs[..., 0] + 1) * (env.nrows - 1) / 2).astype(int)
    cols = np.rint((obs[..., 1] + 1) * (env.ncols - 1) / 2).astype(int)
    cells = set((rows * env.ncols + cols)[mask].tolist())
    fr = np.rint((final[:, 0] + 1) * (env.nrows - 1) / 2).astype(int)
    fc = np.rint((final[:, 1] + 1) * (env.ncols - 1) / 2).astype(int)
    return cells | set((fr * env.ncols + fc).tolist())


def test_counts_equal_a_numpy_count_of_the_same_episodes():
    """Counts after one update hold, per cell, how many of the points visited it, and the bonus
    of a point is sum over its cells of 1/sqrt(1 + n). Guards: counting steps instead of points,
    dropping the final cell (the goal is only ever a final observation), off-by-one cells."""
    env, traj = _episodes("cliff", points=6, n=5, obs="coords")
    est = nv.make("counts", env)
    state = learn(est, est.init(jax.random.key(0)), jax.random.key(1), traj)
    visited = [_numpy_cells(env, traj, p) for p in range(6)]
    expected = np.zeros(env.num_cells)
    for cells in visited:
        expected[list(cells)] += 1
    np.testing.assert_array_equal(np.asarray(state.counts), expected)
    for p, cells in enumerate(visited):
        got = score(est, state, jax.tree.map(lambda x, p=p: x[p], traj))
        want = sum(1 / np.sqrt(1 + expected[c]) for c in cells)
        np.testing.assert_allclose(float(got), want, rtol=1e-5)
    assert expected.sum() > 6  # the random policies left the start cell


def test_counts_hash_the_steps_of_episodes_of_any_length_and_no_padding():
    """Cartpole episodes of random policies end after a few to a few hundred of the 500 steps:
    the visited keys (SimHash) equal a numpy set of the keys of exactly the valid steps and the
    final observations, vmapped over points as the kernel calls it. Guards the chunked loop
    (hashing only up to the longest episode): stopping a chunk early, or hashing the padding
    (the repeated final observation is harmless, a stale observation would not be)."""
    env, traj = _episodes("cartpole", points=4, n=6)
    lengths = np.asarray(traj.mask.sum(-1))
    assert lengths.min() < 25 < lengths.max() < 500  # short and multi-chunk episodes alike
    est = nv.make("counts", env)
    state = est.init(jax.random.key(3))
    got = np.asarray(jax.vmap(est.summary, in_axes=(None, 0))(state, traj))
    for p in range(4):
        obs, mask, final = (np.asarray(x[p]) for x in (traj.obs, traj.mask, traj.final_obs))
        keys = np.asarray(est.keys(state, jnp.asarray(obs[mask])))
        want = set(keys.tolist()) | set(np.asarray(est.keys(state, jnp.asarray(final))).tolist())
        assert set(np.nonzero(got[p])[0].tolist()) == want


def test_counts_on_onehot_cells_match_the_coords_cells():
    """The key is the cell, whatever the observation encodes: the same episodes observed as
    one-hot cells count as they do in coordinates (guards a key read off the wrong axis)."""
    env, traj = _episodes("gridworld", points=4, n=3, obs="coords")
    onehot_env = cm.envs.make("gridworld", obs="onehot")
    as_onehot = lambda o: jax.nn.one_hot(env.index_from_obs(o), env.num_cells)  # noqa: E731
    onehot = traj._replace(obs=as_onehot(traj.obs), final_obs=as_onehot(traj.final_obs))
    counts = []
    for e, t in ((env, traj), (onehot_env, onehot)):
        est = nv.make("counts", e)
        counts.append(np.asarray(learn(est, est.init(jax.random.key(0)), jax.random.key(1), t).counts))
    np.testing.assert_array_equal(counts[0], counts[1])
    assert counts[0].sum() > 4


def test_simhash_keys_are_the_sign_patterns_of_the_projections():
    """Continuous observations are hashed by the signs of fixed random projections (Tang et al.
    2017); a numpy re-computation of the keys gives the same counts."""
    env, traj = _episodes("cartpole", points=3, n=4)
    est = nv.make("counts", env, bits=6)
    state = est.init(jax.random.key(3))
    assert est.num_keys == 64 and state.projection.shape == (4, 6)
    new = learn(est, state, jax.random.key(1), traj)
    A = np.asarray(state.projection)
    expected = np.zeros(64)
    for p in range(3):
        obs = np.concatenate([np.asarray(traj.obs[p])[np.asarray(traj.mask[p])], np.asarray(traj.final_obs[p])])
        keys = ((obs @ A > 0).astype(int) * (2 ** np.arange(6))).sum(-1)
        expected[np.unique(keys)] += 1
    np.testing.assert_array_equal(np.asarray(new.counts), expected)


@pytest.mark.parametrize("options", [dict(train_steps=10), {}], ids=["10-steps", "defaults"])
def test_rnd_error_falls_with_visits_like_a_count(options):
    """Trained on a stream of states from one region, RND's error there falls well below its
    error on a region it never saw, and so does the bonus of a point visiting it (guards a
    predictor that is not trained, or a target that is trained along with it); also with the
    defaults' single Adam step an update."""
    est = nv.make("rnd", cm.envs.make("cartpole"), **options)
    state = est.init(jax.random.key(0))
    key = jax.random.key(1)

    def batch(k, centre):
        x = centre + 0.05 * jax.random.normal(k, (2, 2, 10, 4))
        mask = jnp.ones((2, 2, 10), bool)
        zeros = jnp.zeros((2, 2, 10))
        return cm.Trajectories(x, zeros.astype(jnp.int32), zeros, zeros, mask, jnp.zeros((2, 2), bool),
                               jnp.zeros((2, 2), bool), x[:, :, -1])

    seen, unseen = jnp.array([0.5, 0.0, -0.5, 0.0]), jnp.array([-0.5, 1.0, 0.5, -1.0])
    first = None
    step = jax.jit(lambda s, k, t: learn(est, s, k, t))  # one program for the 60 updates, not 60 eager scans
    for i in range(60):
        state = step(state, jax.random.fold_in(key, i), batch(jax.random.fold_in(key, 1000 + i), seen))
        if i == 0:
            first = state
    target0 = jax.tree.map(np.asarray, first.target)
    for k, v in state.target.items():
        np.testing.assert_array_equal(np.asarray(v), target0[k])  # the target network is fixed
    probe_seen = jax.tree.map(lambda x: x[0], batch(jax.random.key(7), seen))
    probe_unseen = jax.tree.map(lambda x: x[0], batch(jax.random.key(8), unseen))
    b_seen, b_unseen = float(score(est, state, probe_seen)), float(score(est, state, probe_unseen))
    assert b_seen < 0.3 * b_unseen, (b_seen, b_unseen)
    assert float(score(est, state, probe_seen)) < float(score(est, first, probe_seen))


def test_rnd_training_rows_are_a_systematic_sample_with_every_row_equally_likely():
    """Over every random start, each of R rows is drawn exactly once per stride s: no row twice
    (a clamp of the indices past the end to the last row would count it s times more often),
    and the indices past the rows are the ones the loss weighs 0."""
    R, batch, steps = 10, 4, 3000  # stride 3, 4 indices, the last past the rows for starts 1 and 2
    rows = np.asarray(nv._systematic_rows(jax.random.key(0), R, steps, batch))
    assert rows.shape == (steps, 4) and ((rows - rows[:, :1]) == 3 * np.arange(4)).all()
    inside = [r[r < R] for r in rows]
    assert all(len(np.unique(r)) == len(r) for r in inside)
    freq = np.bincount(np.concatenate(inside), minlength=R) / steps  # each row: probability 1/3
    assert np.all(np.abs(freq - 1 / 3) < 4 * np.sqrt(2 / 9 / steps)), freq


def test_forward_bonus_is_the_papers_prediction_error():
    """``forward`` is the paper's Phi: its bonus is the mean over episodes of curiosity.errors."""
    from cameo_mcmc.episodes import curiosity as cur

    env, traj = _episodes("cartpole", points=1, n=4)
    one = jax.tree.map(lambda x: x[0], traj)
    est = nv.make("forward", env)
    state = est.init(jax.random.key(0))
    np.testing.assert_allclose(float(score(est, state, one)),
                               float(np.mean(cur.errors(est.config, state, one, env.num_actions))), rtol=1e-6)
    trained = learn(est, state, jax.random.key(1), traj)
    assert int(trained.num_updates) == est.config.train_steps


@pytest.mark.parametrize("kind,options,match", [
    ("count", {}, "curiosity must be one of"),
    ("counts", {"bits": 0}, "bits must be an integer"),
    ("counts", {"width": 3}, "unexpected option"),
    ("rnd", {"hidden": 0}, "rnd hidden must be"),
    ("rnd", {"scale_rate": 2.0}, "scale_rate"),
    ("forward", {"aggregation": "max"}, "aggregation"),
])
def test_bad_settings_are_one_line_errors(kind, options, match):
    with pytest.raises(ValueError, match=match) as e:
        nv.make(kind, cm.envs.make("cartpole"), **options)
    assert "\n" not in str(e.value)


def test_box_grid_keys_are_numpys_digitised_cells():
    """``bins`` keys: each dimension's cell by numpy's digitize over equal edges of [low, high],
    clipped at the ends, combined in base ``bins``. Fails on a key that swaps the dimensions'
    place values or lets a bound fall outside the last cell."""
    from cameo_mcmc.episodes.novelty import BoxGrid

    low, high, bins = (-1.2, -0.07), (0.6, 0.07), 5
    grid = BoxGrid(low, high, bins)
    obs = np.random.default_rng(0).uniform(np.array(low) - 0.1, np.array(high) + 0.1, (500, 2)).astype(np.float32)
    obs[:2] = [low, high]
    cells = [np.clip(np.digitize(obs[:, i], np.linspace(low[i], high[i], bins + 1)[1:-1]), 0, bins - 1)
             for i in range(2)]
    np.testing.assert_array_equal(np.asarray(grid(jnp.asarray(obs))), cells[0] + bins * cells[1])
    assert grid.num_keys == 25
    with pytest.raises(ValueError, match="over 2"):
        BoxGrid((0.0,) * 8, (1.0,) * 8, 16)
