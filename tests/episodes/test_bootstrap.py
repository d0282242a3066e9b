"""The trajectory bootstrap (paper Sec. IV-B): importance weights, the IS estimate of the
utility, returns-to-go and the first-order TD estimator, against fresh rollouts."""

import jax
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.episodes import bootstrap as bs


def test_is_estimate_agrees_with_fresh_rollouts():
    """Bootstrap's importance-sampling estimate of E_theta'[exp(G / T)] on the gridworld
    agrees with a large fresh-rollout estimate within its standard error."""
    m = models.get("gridworld")
    theta = m.policy.init(jax.random.key(0))
    theta_new = theta + 0.05 * jax.random.normal(jax.random.key(1), theta.shape)
    T = 5.0
    traj = cm.rollout(m.env, m.policy, theta, jax.random.key(2), 4000)
    log_w = bs.log_weights(m.policy, theta_new, traj)
    u = np.exp(np.asarray(traj.returns(), np.float64) / T)
    wu = np.exp(np.asarray(log_w, np.float64)) * u
    est, se = wu.mean(), wu.std() / np.sqrt(len(wu))
    np.testing.assert_allclose(np.exp(float(bs.log_is_utility(log_w, traj.returns(), T, False))), est, rtol=1e-4)
    fresh = cm.rollout(m.env, m.policy, theta_new, jax.random.key(3), 40000)
    uf = np.exp(np.asarray(fresh.returns(), np.float64) / T)
    truth, se_f = uf.mean(), uf.std() / np.sqrt(len(uf))
    assert abs(est - truth) < 3 * np.hypot(se, se_f), (est, se, truth, se_f)
    # ... and the IS sample is informative: the proposal's change shows in the weights.
    assert 100 < float(bs.effective_sample_size(log_w)) < 4000


@pytest.mark.parametrize("seed", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_td_estimator_tracks_the_proposal_return(seed):
    """At theta' != theta the first-order TD estimate on theta's episodes moves from
    E_theta[G] towards E_theta'[G] (4000 episodes each): it lands within 40 % of their gap
    from E_theta'[G]. A dropped or sign-flipped correction (the estimate at theta' = theta,
    where it is zero by construction, cannot see either) fails."""
    m = models.get("cliff")
    theta = m.policy.init(jax.random.key(seed))
    theta_new = theta + 0.15 * jax.random.normal(jax.random.key(10 + seed), theta.shape)
    traj = cm.rollout(m.env, m.policy, theta, jax.random.key(1), 4000)
    v = bs.fit_value(traj, 0.9)
    td = float(np.mean(bs.td_first_order_returns(m.policy, theta_new, traj, v, 0.9)))
    here = float(np.mean(traj.returns(0.9)))
    there = float(np.mean(cm.rollout(m.env, m.policy, theta_new, jax.random.key(2), 4000).returns(0.9)))
    assert abs(there - here) > 1.0
    assert abs(td - there) < 0.4 * abs(there - here), (here, there, td)


def test_td_estimator_is_exact_at_theta_and_returns_to_go():
    m = models.get("cliff")
    theta = m.policy.init(jax.random.key(0))
    traj = cm.rollout(m.env, m.policy, theta, jax.random.key(1), 8)
    v = bs.fit_value(traj, 0.9)
    np.testing.assert_allclose(bs.td_first_order_returns(m.policy, theta, traj, v, 0.9),
                               traj.returns(0.9), rtol=1e-5)
    rtg = np.asarray(bs.returns_to_go(traj, 0.9))
    np.testing.assert_allclose(rtg[:, 0], traj.returns(0.9), rtol=1e-5)
