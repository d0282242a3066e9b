"""The clipped Gaussian policy over a box of actions: densities against scipy, the bootstrap's
weights against a direct density ratio, common random numbers, and a planted density bug."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

import cameo_mcmc as cm
from cameo_mcmc.episodes import bootstrap
from cameo_mcmc.episodes.estimators import UtilityEstimator
from cameo_mcmc.episodes.rollout import action_uniforms


@pytest.fixture(scope="module")
def pendulum():
    env = cm.envs.make("pendulum")
    return env, cm.GaussianPolicy.for_env(env, std=0.3)


def _scipy_logpdf(policy, theta, obs, actions):
    """The censored normal's log-density from the network's numpy forward pass and scipy."""
    lo, hi = np.array(policy.action_low), np.array(policy.action_high)
    c, h = (hi + lo) / 2, (hi - lo) / 2
    o = (obs - (np.array(policy.obs_high) + policy.obs_low) / 2) / ((np.array(policy.obs_high) - policy.obs_low) / 2)
    mean = c + h * policy.mean_network.numpy_logits(np.asarray(theta)[: policy.mean_network.num_params], o)
    sd = h * policy.std
    out = np.where(actions <= lo, stats.norm.logcdf(lo, mean, sd),
                   np.where(actions >= hi, stats.norm.logsf(hi, mean, sd), stats.norm.logpdf(actions, mean, sd)))
    return out.sum(-1)


def test_log_density_matches_scipy_inside_and_at_the_bounds(pendulum):
    env, policy = pendulum
    theta = policy.init(jax.random.key(0))
    obs = np.asarray(jax.vmap(env.reset)(jax.random.split(jax.random.key(1), 300))[0])
    actions = np.random.default_rng(0).uniform(-2.5, 2.5, (300, 1)).astype(np.float32)
    actions = np.clip(actions, -2.0, 2.0)  # about a tenth on each bound: the point masses
    assert (actions == 2.0).sum() > 10 and (actions == -2.0).sum() > 10
    got = np.asarray(policy.log_prob(theta, obs, actions))
    np.testing.assert_allclose(got, _scipy_logpdf(policy, theta, obs, actions), atol=2e-4, rtol=1e-4)


def test_played_actions_and_their_log_probs(pendulum):
    """rollout stores the clipped action and its censored log-density; the actions are clip(m +
    s z) with z = Phi^-1 of the uniforms (the correlated kernel's noise is the actions' normals)."""
    env, policy = pendulum
    theta = 2.0 * policy.init(jax.random.key(2))
    key = jax.random.key(3)
    traj = cm.rollout(env, policy, theta, key, 4)
    assert traj.actions.shape == (4, env.max_steps, 1) and traj.actions.dtype == jnp.float32
    a = np.asarray(traj.actions)
    assert a.min() >= -2.0 and a.max() <= 2.0 and (np.abs(a) == 2.0).any()
    np.testing.assert_allclose(np.asarray(traj.log_probs), np.where(
        traj.mask, _scipy_logpdf(policy, theta, np.asarray(traj.obs), a), 0.0), atol=2e-4, rtol=1e-4)
    u = action_uniforms(env, key, 4, noise_shape=policy.noise_shape)
    assert u.shape == (4, env.max_steps, 1)
    again = cm.rollout(env, policy, theta, key, 4, action_uniforms=u)
    np.testing.assert_array_equal(np.asarray(again.actions), a)
    mean, sd = policy.mean_and_std(theta, traj.obs)
    z = jax.scipy.special.ndtri(u)
    np.testing.assert_allclose(a, np.clip(np.asarray(mean + sd * z), -2, 2), atol=1e-5)


def test_correlated_noise_is_the_actions_standard_normals(pendulum):
    env, policy = pendulum
    est = UtilityEstimator(env, policy, num_episodes=3, temperature=10.0, gamma=1.0)
    assert est.noise_shape == (3, env.max_steps)
    noise = 0.5 * jax.random.normal(jax.random.key(4), est.noise_shape)
    u, _ = est.uniforms(noise)
    theta = 0.3 * policy.init(jax.random.key(5))  # a small mean: few actions clipped
    traj = cm.rollout(env, policy, theta, jax.random.key(6), 3, action_uniforms=u)
    mean, sd = policy.mean_and_std(theta, traj.obs)
    np.testing.assert_allclose(np.asarray(traj.actions)[..., 0],
                               np.clip(np.asarray(mean + sd * noise[..., None])[..., 0], -2, 2), atol=1e-4)


def test_bootstrap_weights_are_the_direct_density_ratio(pendulum):
    env, policy = pendulum
    theta = policy.init(jax.random.key(7))
    theta_new = theta + 0.05 * jax.random.normal(jax.random.key(8), theta.shape)
    traj = cm.rollout(env, policy, theta, jax.random.key(9), 5)
    got = np.asarray(bootstrap.log_weights(policy, theta_new, traj))
    obs, a, m = np.asarray(traj.obs), np.asarray(traj.actions), np.asarray(traj.mask)
    want = np.where(m, _scipy_logpdf(policy, theta_new, obs, a) - _scipy_logpdf(policy, theta, obs, a), 0).sum(-1)
    np.testing.assert_allclose(got, want, atol=5e-3, rtol=1e-3)


class _ClipIgnored(cm.GaussianPolicy):
    """The planted bug: the normal density at the played action, as if it had not been clipped."""

    def log_prob(self, theta, obs, action):
        mean, sd = self.mean_and_std(theta, obs)
        return jnp.sum(jax.scipy.stats.norm.logpdf(action, mean, sd), axis=-1)


def _importance_z(policy, n=200_000):
    """z-score of the importance-sampling estimate of E_theta'[a] from actions of theta against
    a direct Monte Carlo estimate under theta', at one observation where a third of the actions
    sit on the upper bound."""
    obs = jnp.array([1.0, 0.0, 0.0])
    theta = jnp.zeros(policy.num_params).at[-1].set(0.6)  # the output bias: the mean at 0.6 of the half-width
    theta_new = jnp.zeros(policy.num_params).at[-1].set(0.8)
    u1, u2 = jax.random.uniform(jax.random.key(10), (2, n, 1))
    a = jax.vmap(lambda u: policy.act(theta, obs, u)[0])(u1)
    log_w = jax.vmap(lambda x: policy.log_prob(theta_new, obs, x) - policy.log_prob(theta, obs, x))(a)
    is_terms = np.asarray(jnp.exp(log_w) * a[:, 0])
    direct = np.asarray(jax.vmap(lambda u: policy.act(theta_new, obs, u)[0])(u2)[:, 0])
    se = np.sqrt(is_terms.var() / n + direct.var() / n)
    return (is_terms.mean() - direct.mean()) / se


def test_importance_weights_are_unbiased_and_a_planted_clip_bug_is_not():
    env = cm.envs.make("pendulum")
    good = cm.GaussianPolicy.for_env(env, std=0.3)
    assert abs(_importance_z(good)) < 4
    bad = _ClipIgnored(good.mean_network, good.action_low, good.action_high, std=0.3, obs_low=good.obs_low,
                       obs_high=good.obs_high)
    assert abs(_importance_z(bad)) > 8


def test_learned_std_and_mean_action(pendulum):
    env, _ = pendulum
    policy = cm.GaussianPolicy.for_env(env, learn_std=True, std=0.5)
    theta = policy.init(jax.random.key(11))
    assert policy.num_params == policy.mean_network.num_params + 1
    assert policy.param_names()[-1] == "log_std[0]"
    np.testing.assert_allclose(float(theta[-1]), np.log(0.5), rtol=1e-6)
    obs = jnp.zeros((5, 3))
    _, sd = policy.mean_and_std(theta.at[-1].set(np.log(0.1)), obs)
    np.testing.assert_allclose(np.asarray(sd), 0.2, rtol=1e-5)  # 0.1 of the half-width 2
    greedy = policy.mean_action()
    a, lp = greedy.act(theta, obs, jnp.full((5, 1), 0.99))
    np.testing.assert_allclose(np.asarray(a), np.asarray(policy.greedy(theta, obs)))
    assert (np.asarray(lp) == 0).all()


def test_bad_policies_are_one_line_errors():
    env = cm.envs.make("mountaincar-continuous")
    with pytest.raises(ValueError, match="discrete actions"):
        cm.GaussianPolicy.for_env(cm.envs.make("cartpole"))
    with pytest.raises(ValueError, match="std"):
        cm.GaussianPolicy.for_env(env, std=0.0)
    with pytest.raises(ValueError, match="finite bounds"):
        cm.GaussianPolicy(cm.MLPPolicy(2, 1), (-np.inf,), (1.0,))
    with pytest.raises(ValueError, match="1 output"):
        cm.GaussianPolicy(cm.MLPPolicy(2, 3), (-1.0,), (1.0,))
    mlp = cm.MLPPolicy(2, 2)
    with pytest.raises(ValueError, match="does not fit.*continuous"):
        cm.rollout(env, mlp, mlp.init(jax.random.key(0)), jax.random.key(1), 2)
    pend = cm.GaussianPolicy.for_env(cm.envs.make("pendulum"))
    with pytest.raises(ValueError, match="does not fit"):
        cm.rollout(env, pend, pend.init(jax.random.key(0)), jax.random.key(1), 2)


class _PointMass(cm.envs.Environment):
    """A 2-D point pushed by a 2-component action in [-1, 1]^2, 30 steps: a task with more than
    one action component (the rollout's uniforms are then [step, episode, component])."""

    name = "point-mass"
    obs_size, num_actions, max_steps = 2, 0, 30
    action_low, action_high = (-1.0, -1.0), (1.0, 1.0)
    obs_low, obs_high = (-5.0, -5.0), (5.0, 5.0)

    def __hash__(self):
        return 7

    def __eq__(self, other):
        return isinstance(other, _PointMass)

    def reset(self, key):
        x = jax.random.uniform(key, (2,), minval=-1.0, maxval=1.0)
        return x, (x, jnp.zeros((), jnp.int32))

    def observe(self, state):
        return state[0]

    def step(self, key, state, action):
        x = jnp.clip(state[0] + 0.1 * jnp.clip(action, -1, 1), -5, 5)
        t = state[1] + 1
        return x, (x, t), -jnp.sum(x**2), jnp.sum(x**2) < 0.01, self._truncated(t)


def test_two_action_components_draw_their_own_uniforms_whatever_the_chunking():
    """Fails if the uniforms of a multi-component action were laid out differently by the lazy
    per-chunk rows and by ``action_uniforms`` (the correlated kernel's path), or shared between
    components."""
    env = _PointMass()
    policy = cm.GaussianPolicy.for_env(env, std=0.5)
    theta = policy.init(jax.random.key(0))
    key = jax.random.key(1)
    ref = cm.rollout(env, policy, theta, key, 3)
    assert ref.actions.shape == (3, 30, 2)
    for chunk in (1, 7, 30):
        got = cm.rollout(env, policy, theta, key, 3, chunk_size=chunk)
        np.testing.assert_array_equal(np.asarray(got.actions), np.asarray(ref.actions))
    u = action_uniforms(env, key, 3, noise_shape=policy.noise_shape)
    given = cm.rollout(env, policy, theta, key, 3, action_uniforms=u)
    np.testing.assert_array_equal(np.asarray(given.actions), np.asarray(ref.actions))
    a = np.asarray(ref.actions)[np.asarray(ref.mask)]
    assert np.abs(np.corrcoef(a[:, 0] - a[:, 0].mean(), a[:, 1] - a[:, 1].mean())[0, 1]) < 0.5
