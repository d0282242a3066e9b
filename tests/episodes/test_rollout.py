"""Rollouts: masking, returns, replay through the env, chunking invariance, vmap over theta."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

import cameo_mcmc as cm
from cameo_mcmc import envs
from cameo_mcmc.episodes.gaussian_policy import default_policy
from cameo_mcmc.episodes.rollout import action_uniforms


def setup(name, seed=0, **kw):
    env = envs.make(name, **kw)
    policy = default_policy(env)
    return env, policy, policy.init(jax.random.key(seed))


@pytest.mark.parametrize("name", envs.NAMES)
def test_shapes_mask_and_flags(name):
    env, policy, theta = setup(name)
    tr = cm.rollout(env, policy, theta, jax.random.key(1), 16)
    E, T = 16, env.max_steps
    assert tr.obs.shape == (E, T, env.obs_size) and tr.actions.shape == (E, T, *policy.noise_shape)
    assert tr.rewards.dtype == jnp.float32 and tr.mask.dtype == jnp.bool_
    mask = np.asarray(tr.mask)
    lengths = np.asarray(tr.lengths)
    # The mask is a prefix: steps 0..length-1 happened, nothing after.
    np.testing.assert_array_equal(mask, np.arange(T)[None] < lengths[:, None])
    assert (lengths >= 1).all()
    # Every episode ends exactly one way; truncated ones ran max_steps steps.
    term, trunc = np.asarray(tr.terminated), np.asarray(tr.truncated)
    assert (term ^ trunc).all()
    assert (lengths[trunc] == T).all()
    assert (np.asarray(tr.rewards)[~mask] == 0).all() and (np.asarray(tr.log_probs)[~mask] == 0).all()
    if not env.continuous:  # probabilities (a continuous action's density may exceed 1)
        assert (np.asarray(tr.log_probs)[mask] <= 0).all()


@pytest.mark.parametrize("name", envs.NAMES)
def test_replay_through_env_and_policy(name):
    """Stepping the env with the recorded actions reproduces obs, rewards and log-probs."""
    env, policy, theta = setup(name, seed=3)
    tr = cm.rollout(env, policy, theta, jax.random.key(2), 4)
    _, states = jax.vmap(env.reset)(jax.random.split(jax.random.split(jax.random.key(2), 3)[0], 4))
    # one compiled program per function for the episode's up to 999 steps (eager calls re-trace each step)
    step, observe = jax.jit(jax.vmap(env.step)), jax.jit(jax.vmap(env.observe))
    log_prob = jax.jit(policy.log_prob)
    tr = jax.tree.map(np.asarray, tr)
    keys = jax.random.split(jax.random.key(0), 4)
    tol = 1e-4 if env.continuous else 1e-6  # the pendulum's float32 ulps grow over its 200 steps in two programs
    for t in range(int(tr.lengths.max())):
        live = tr.mask[:, t]
        np.testing.assert_allclose(np.asarray(observe(states))[live], tr.obs[:, t][live], atol=tol)
        lp = log_prob(theta, tr.obs[:, t], tr.actions[:, t])
        np.testing.assert_allclose(np.asarray(lp)[live], tr.log_probs[:, t][live], atol=1e-5)
        _, states, r, _, _ = step(keys, states, tr.actions[:, t])
        np.testing.assert_allclose(np.asarray(r)[live], tr.rewards[:, t][live], rtol=tol, atol=tol)
    final = np.asarray(observe(states))
    short = np.asarray(tr.lengths) == int(tr.lengths.max())
    np.testing.assert_allclose(final[short], np.asarray(tr.final_obs)[short], atol=tol)


def test_returns_discounted_over_valid_steps():
    env, policy, theta = setup("cliff", seed=5)
    tr = cm.rollout(env, policy, theta, jax.random.key(0), 8)
    for gamma in (1.0, 0.9):
        got = np.asarray(tr.returns(gamma))
        r, m = np.asarray(tr.rewards, np.float64), np.asarray(tr.mask)
        want = [sum(gamma**t * r[e, t] for t in range(r.shape[1]) if m[e, t]) for e in range(8)]
        np.testing.assert_allclose(got, want, rtol=1e-5)
    nxt = np.asarray(tr.next_obs())
    np.testing.assert_array_equal(nxt[:, :-1], np.asarray(tr.obs)[:, 1:])


@pytest.mark.parametrize("name", ["cartpole", "gridworld", "mountaincar-continuous"])
def test_early_exit_does_not_change_results(name):
    env, policy, theta = setup(name, seed=1)
    ref = cm.rollout(env, policy, theta, jax.random.key(7), 12, chunk_size=env.max_steps)
    for chunk in (1, 7, 32):
        got = cm.rollout(env, policy, theta, jax.random.key(7), 12, chunk_size=chunk)
        for a, b in zip(ref, got):
            np.testing.assert_array_equal(a, b)


def test_vmap_over_theta_equals_one_by_one():
    env, policy, _ = setup("acrobot")
    thetas = jax.vmap(policy.init)(jax.random.split(jax.random.key(0), 3))
    keys = jax.random.split(jax.random.key(1), 3)
    batched = jax.jit(jax.vmap(lambda th, k: cm.rollout(env, policy, th, k, 5)))(thetas, keys)
    for c in range(3):
        one = cm.rollout(env, policy, thetas[c], keys[c], 5)
        for a, b in zip(one, batched):
            np.testing.assert_allclose(a, b[c], atol=1e-5)


def test_actions_follow_the_policy():
    """First actions on the gridworld are distributed as softmax(logits(start obs))."""
    env, policy, theta = setup("gridworld", seed=2)
    tr = cm.rollout(env, policy, theta, jax.random.key(3), 4000)
    counts = np.bincount(np.asarray(tr.actions[:, 0]), minlength=4)
    probs = np.asarray(jax.nn.softmax(policy.logits(theta, env.reset(jax.random.key(0))[0])))
    probs = probs.astype(np.float64)
    probs /= probs.sum()
    assert stats.chisquare(counts, 4000 * probs).pvalue > 1e-3


def test_bad_input():
    env, policy, theta = setup("cartpole")
    with pytest.raises(ValueError, match="num_episodes"):
        cm.rollout(env, policy, theta, jax.random.key(0), 0)
    with pytest.raises(ValueError, match="num_params=58"):
        cm.rollout(env, policy, theta[:-1], jax.random.key(0), 2)
    with pytest.raises(ValueError, match="does not fit env"):
        cm.rollout(envs.make("acrobot"), policy, theta, jax.random.key(0), 2)
    with pytest.raises(ValueError, match="chunk_size"):
        cm.rollout(env, policy, theta, jax.random.key(0), 2, chunk_size=0)


def test_inactive_chains_run_no_episodes():
    env, policy, _ = setup("cliff")
    thetas = jax.vmap(policy.init)(jax.random.split(jax.random.key(0), 3))
    keys = jax.random.split(jax.random.key(1), 3)
    active = jnp.array([True, False, True])
    tr = jax.jit(jax.vmap(lambda th, k, a: cm.rollout(env, policy, th, k, 4, active=a)))(
        thetas, keys, active)
    assert int(tr.mask[1].sum()) == 0 and not bool(tr.terminated[1].any())
    for c in (0, 2):
        one = cm.rollout(env, policy, thetas[c], keys[c], 4)
        np.testing.assert_array_equal(one.actions, tr.actions[c])
    none = cm.rollout(env, policy, thetas[0], keys[0], 4, active=False)
    assert int(none.lengths.sum()) == 0


def test_given_action_uniforms_reproduce_the_default_draws():
    """Passing the uniforms rollout would draw (``action_uniforms``) gives the same episodes,
    alone and vmapped over chains; other uniforms change them (guards a transposed or shifted
    [episode, time] layout, or padding that leaks into the episodes, in the correlated PM path)."""
    env = cm.envs.make("cliff")  # 100 steps in chunks of 7: the last chunk is padded
    policy = cm.MLPPolicy.for_env(env)
    thetas = jax.vmap(policy.init)(jax.random.split(jax.random.key(0), 3))
    keys = jax.random.split(jax.random.key(1), 3)
    u = jax.vmap(lambda k: action_uniforms(env, k, 5, chunk_size=7))(keys)
    plain = jax.vmap(lambda th, k: cm.rollout(env, policy, th, k, 5, chunk_size=7))(thetas, keys)
    given = jax.vmap(lambda th, k, uu: cm.rollout(env, policy, th, k, 5, chunk_size=7,
                                                  action_uniforms=uu))(thetas, keys, u)
    for a, b in zip(plain, given):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    other = cm.rollout(env, policy, thetas[0], keys[0], 5, action_uniforms=1.0 - u[0])
    assert not np.array_equal(np.asarray(other.actions), np.asarray(plain.actions[0]))
    with pytest.raises(ValueError, match="action_uniforms must have shape"):
        cm.rollout(env, policy, thetas[0], keys[0], 5, action_uniforms=u[0, :, :-1])


def test_uniform_rows_are_jax_random_uniform_bit_for_bit():
    """Each chunk of the rollout computes its own rows of the action uniforms
    (``rollout.uniform_rows``); they must be exactly ``jax.random.uniform``'s entries, or the
    draws would depend on the early exit. Fails if a JAX upgrade changed threefry's counter
    layout or the bits-to-float construction (then the rollout must draw up front again)."""
    from cameo_mcmc.episodes.rollout import _rows_computable, uniform_rows
    for key in (jax.random.key(3), jax.random.PRNGKey(4)):
        key = cm.keys.as_key(key)
        assert _rows_computable(key)
        full = np.asarray(jax.random.uniform(key, (510, 20)))
        for start, rows in ((0, 50), (50, 50), (460, 50), (7, 3)):
            np.testing.assert_array_equal(np.asarray(jax.jit(uniform_rows, static_argnums=(2, 3))(
                key, start, rows, 20)), full[start:start + rows])
    assert not _rows_computable(jax.random.key(0, impl="rbg"))
    env = envs.make("cartpole")
    policy = cm.MLPPolicy.for_env(env)
    theta = policy.init(jax.random.key(1))
    rbg = jax.random.key(5, impl="rbg")  # another key implementation: drawn up front
    a = cm.rollout(env, policy, theta, rbg, 3)
    b = cm.rollout(env, policy, theta, rbg, 3, action_uniforms=action_uniforms(env, rbg, 3))
    np.testing.assert_array_equal(a.actions, b.actions)


def test_batched_rollout_blocks_do_not_change_any_policys_episodes():
    """``batched_rollout`` runs fixed blocks of policies (the last padded) so one program
    serves every batch size: policy m's episodes are ``rollout(theta_m, keys[m])`` whatever M.
    Fails if the padding leaked into the output, or blocks were misaligned with the keys."""
    from cameo_mcmc.episodes.rollout import batched_rollout

    env = envs.make("cartpole")
    policy = cm.MLPPolicy.for_env(env, init_scale=1.0)
    thetas = jax.vmap(policy.init)(jax.random.split(jax.random.key(0), 7))
    keys = jax.random.split(jax.random.key(1), 7)
    f = batched_rollout(env, policy, 3, block=4)
    got = f(thetas, keys)
    assert got.actions.shape[:2] == (7, 3)
    for m in (0, 4, 6):
        one = cm.rollout(env, policy, thetas[m], keys[m], 3)
        np.testing.assert_array_equal(got.actions[m], one.actions)
        np.testing.assert_array_equal(got.lengths[m], one.lengths)
    np.testing.assert_array_equal(f(thetas[5:6], keys[5:6]).actions[0], got.actions[5])
