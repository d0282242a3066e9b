import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc.episodes import curiosity as cur
from cameo_mcmc.episodes.chunked import masked_time_mean


def _traj(name="cartpole", n=6, seed=0):
    env = cm.envs.make(name)
    p = cm.MLPPolicy.for_env(env)
    return env, cm.rollout(env, p, p.init(jax.random.key(seed)), jax.random.key(seed + 1), n)


def test_errors_are_the_masked_mean_squared_prediction_error():
    env, tr = _traj()
    cfg = cur.Curiosity()
    st = cur.init(cfg, jax.random.key(0), env.obs_size, env.num_actions)
    got = cur.errors(cfg, st, tr, env.num_actions)
    p = st.params
    x = (np.asarray(tr.obs) - np.asarray(st.obs_mean)) / np.sqrt(np.maximum(np.asarray(st.obs_var), cfg.min_var))
    y = (np.asarray(tr.next_obs()) - np.asarray(st.obs_mean)) / np.sqrt(np.maximum(np.asarray(st.obs_var), cfg.min_var))
    pred = np.maximum(x @ np.asarray(p["W1"]) + np.asarray(p["b1"]), 0) @ np.asarray(p["W2"]) + np.asarray(p["b2"])
    sq = ((pred - y) ** 2).mean(-1)
    m = np.asarray(tr.mask)
    np.testing.assert_allclose(got, (sq * m).sum(-1) / m.sum(-1), rtol=1e-4)


def test_masked_time_mean_skips_padding_without_changing_results_and_vmaps():
    env, tr = _traj("acrobot", n=4)
    f = lambda w, o: jnp.sum(o * w, axis=-1) ** 2  # noqa: E731
    w = jnp.arange(6.0)
    direct = (np.asarray(f(w, tr.obs)) * np.asarray(tr.mask)).sum(-1) / np.asarray(tr.mask).sum(-1)
    for chunk in (7, 50, 500):
        np.testing.assert_allclose(masked_time_mean(f, w, (tr.obs,), tr.mask, chunk), direct, rtol=1e-5)
    ws = jnp.stack([w, 2 * w])
    both = jax.vmap(lambda w: masked_time_mean(f, w, (tr.obs,), tr.mask, 50))(ws)
    np.testing.assert_allclose(both[1], 4 * direct, rtol=1e-5)


def test_training_lowers_the_error_on_what_it_saw():
    env, tr = _traj("cliff", n=20)
    cfg = cur.Curiosity(train_steps=20)
    st = cur.init(cfg, jax.random.key(0), env.obs_size, env.num_actions)
    st1, upd = cur.update(cfg, st, jax.random.key(1), tr, env.num_actions)
    before = float(cur.errors(cfg, st1._replace(params=st.params, opt_state=st.opt_state), tr, 4).mean())
    for i in range(5):
        st1, upd = cur.update(cfg, st1, jax.random.key(2 + i), tr, env.num_actions)
    assert float(cur.errors(cfg, st1, tr, 4).mean()) < 0.5 * before
    assert int(st1.num_updates) == 120 and not bool(upd.nonfinite)
    # The normaliser holds the running mean of the cells visited.
    valid = np.asarray(tr.obs)[np.asarray(tr.mask)]
    np.testing.assert_allclose(st1.obs_mean, valid.mean(0), atol=1e-5)


def test_disabled_update_is_a_no_op():
    env, tr = _traj("gridworld")
    cfg = cur.Curiosity()
    st = cur.init(cfg, jax.random.key(0), env.obs_size, env.num_actions)
    st2, upd = cur.update(cfg, st, jax.random.key(1), tr, env.num_actions, enabled=False)
    for a, b in zip(jax.tree.leaves(st), jax.tree.leaves(st2)):
        np.testing.assert_array_equal(a, b)
    assert np.isnan(float(upd.loss))


def test_aggregations_sum_and_standardised():
    """"sum" is the per-step mean times the episode length; "standardised" is (mean - m) / s
    with the running m, s. Fails if sum counted padding or standardising used stale stats."""
    env, tr = _traj("cliff", n=8)
    base = cur.Curiosity()
    st = cur.init(base, jax.random.key(0), env.obs_size, env.num_actions)
    mean = np.asarray(cur.errors(base, st, tr, 4))
    got_sum = np.asarray(cur.errors(cur.Curiosity(aggregation="sum"), st, tr, 4))
    np.testing.assert_allclose(got_sum, mean * np.asarray(tr.lengths), rtol=1e-5)
    std_cfg = cur.Curiosity(aggregation="standardised", scale_rate=0.5, scale_floor=0.0)
    # Before any statistics: mean 0, variance 1, so L is the raw per-step mean.
    np.testing.assert_allclose(cur.errors(std_cfg, st, tr, 4), mean, rtol=1e-6)
    st1 = cur.update_error_scale(std_cfg, st, cur.errors(std_cfg, st, tr, 4))
    np.testing.assert_allclose(st1.error_mean, mean.mean(), rtol=1e-5)
    np.testing.assert_allclose(st1.error_var, mean.var(), rtol=1e-4)
    z = np.asarray(cur.errors(std_cfg, st1, tr, 4))
    np.testing.assert_allclose(z, (mean - mean.mean()) / mean.std(), rtol=1e-3, atol=1e-5)
    # A second batch moves the statistics by the EMA rate toward its own.
    shifted = z + 2.0  # raw errors 2 sd higher
    st2 = cur.update_error_scale(std_cfg, st1, shifted)
    np.testing.assert_allclose(st2.error_mean, mean.mean() + 0.5 * 2.0 * mean.std(), rtol=1e-4)
    # Disabled (frozen Phi): the scale stays, so the target stays fixed.
    st3 = cur.update_error_scale(std_cfg, st1, shifted, enabled=False)
    np.testing.assert_array_equal(st3.error_mean, st1.error_mean)
    np.testing.assert_array_equal(st3.error_var, st1.error_var)
    # Other aggregations never touch it.
    st4 = cur.update_error_scale(base, st, mean)
    np.testing.assert_array_equal(st4.error_count, st.error_count)
    import pytest

    with pytest.raises(ValueError, match="aggregation"):
        cur.Curiosity(aggregation="max")


def test_standardised_sd_is_floored_on_a_plateau():
    """Identical episodes (a chain stuck on one deterministic policy) give zero spread; the
    z-score must stay bounded (floor = scale_floor x |mean|). Fails if the sd could reach 0."""
    env, tr = _traj("cliff", n=4)
    cfg = cur.Curiosity(aggregation="standardised")
    st = cur.init(cfg, jax.random.key(0), env.obs_size, env.num_actions)
    same = jnp.full(6, 2.0)
    st1 = cur.update_error_scale(cfg, st, same)  # first batch: mean 2, variance 0
    assert float(st1.error_var) < 1e-9
    z = (3.0 - 2.0) / float(cur._error_sd(cfg, st1))
    assert z == pytest.approx(1.0 / (0.1 * 2.0))
