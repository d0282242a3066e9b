"""The paper's Algorithm 1 on the RL models."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models


def test_mcwm_runs_2n_episodes_and_reports_returns():
    """Each MCwM step runs N episodes for the proposal and N *fresh* ones for the current
    point: each estimate's env steps are N x its mean length, and the current point's
    estimate is not the one the chain kept from the previous step (a kernel that forgot to
    refresh, i.e. exact PM, fails; "2N episodes of at least one step" did not)."""
    m = models.get("cliff")
    res = cm.sample(cm.mcwm(m, num_episodes=4), jax.random.key(0), num_chains=2, num_steps=10,
                    progress=False)
    info = res.infos
    assert (np.asarray(info.num_estimates) == 2).all()
    for aux in (info.proposal_aux, info.current_aux):
        np.testing.assert_allclose(np.asarray(aux.env_steps), 4 * np.asarray(aux.mean_length), rtol=1e-6)
    acc = np.asarray(info.is_accepted)
    kept = np.where(acc, np.asarray(info.proposal_log_estimate), np.asarray(info.current_log_estimate))
    cur = np.asarray(info.current_log_estimate)
    assert (cur[:, 1:] != kept[:, :-1]).mean() > 0.5  # refreshed, not the stored estimate
    assert np.isfinite(cur).all()


def test_exact_variant_runs_n_episodes():
    m = models.get("gridworld")
    alg = cm.mcwm(m, num_episodes=4, refresh_current=False)
    assert alg.kernel_name == "pm"
    res = cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=5, progress=False)
    assert (np.asarray(res.infos.num_estimates) == 1).all()


def test_mcwm_improves_cartpole():
    """A recovery check of the kernel: from prior draws (~20 steps) MCwM climbs to long
    episodes (fails if the acceptance test were inverted or the estimate ignored). Pinned to
    the paper preset (box prior), the setting the thresholds were set on."""
    m = models.get("cartpole", preset="paper")
    res = cm.sample(cm.mcwm(m), jax.random.key(0), num_chains=4, num_steps=150, progress=False)
    ret = np.asarray(res.infos.current_aux.mean_return)
    assert ret[:, :5].mean() < 60
    assert ret[:, -20:].mean() > 150, ret[:, -20:].mean(1)


def test_utility_estimator_matches_its_rollouts():
    m = models.get("cartpole")
    est = cm.UtilityEstimator(m.env, m.policy, 20, 10.0, 0.99)
    th = m.policy.init(jax.random.key(0))
    log_u, traj = est.estimate(jax.random.key(1), th)
    g = np.asarray(traj.returns(0.99), np.float64)
    np.testing.assert_allclose(float(log_u), np.log(np.mean(np.exp(g / 10.0))), rtol=1e-5)
    log_u2, summary = est(jax.random.key(1), th)
    assert float(log_u2) == float(log_u)
    np.testing.assert_allclose(float(summary.mean_return), float(traj.returns().mean()))


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(sigma=0.0), "sigma"), (dict(sigma=-1.0), "sigma"),
        (dict(num_episodes=0), "num_episodes"), (dict(temperature=0.0), "temperature"),
        (dict(temperature=-2.0), "temperature"), (dict(gamma=0.0), "gamma"),
        (dict(gamma=1.5), "gamma"), (dict(colour=1), "unknown hyperparameter"),
    ],
)
def test_bad_hyperparameters(kw, match):
    with pytest.raises(ValueError, match=match):
        cm.mcwm(models.get("cartpole"), **kw)


def test_estimate_of_a_deterministic_policy_is_its_return_over_t():
    """A policy that always steps right from the cliff's start walks into the cliff at once
    (terminal pit): every episode returns exactly -10, so log U_N = -10 / T for any N and T
    (an estimator that averaged in log space, dropped the 1/N or divided by T twice fails)."""
    m = models.get("cliff", pit="terminal", obs="coords")
    theta = np.zeros(m.policy.num_params, np.float32)
    theta[-3] = 60.0  # output bias of action 1 (right): probability 1 in float32
    for n, t in ((1, 1.0), (7, 0.5), (20, 30.0)):
        log_u, summary = cm.UtilityEstimator(m.env, m.policy, n, t, 1.0)(jax.random.key(n), jnp.asarray(theta))
        assert float(summary.mean_return) == -10.0 and float(summary.mean_length) == 1.0
        np.testing.assert_allclose(float(log_u), -10.0 / t, rtol=1e-6)


def test_the_exp_mean_utility_reaches_the_kernels_and_is_recorded():
    """``utility="exp-mean"`` on pm, mcwm and de: the chain's log-estimate is its episodes' mean
    return over T (gamma = 1), the choice is in the hyperparameters, a misspelling is an error
    naming the choices, and the tempered kernels (whose levels read the per-episode terms of the
    paper's utility) refuse it rather than silently using another target."""
    m = models.get("cartpole")
    for kernel, chains in (("pm", 2), ("mcwm", 2), ("de", 4)):
        algo = m.algorithm(kernel, num_episodes=3, temperature=4.0, utility="exp-mean")
        assert algo.hyperparameters["utility"] == "exp-mean"
        res = cm.sample(algo, jax.random.key(0), num_chains=chains, num_steps=3, progress=False)
        aux = res.infos.proposal_aux
        np.testing.assert_allclose(np.asarray(res.infos.proposal_log_estimate),
                                   np.asarray(aux.mean_return) / 4.0, rtol=1e-5)
    with pytest.raises(ValueError, match="utility must be one of"):
        m.algorithm("pm", utility="mean")
    with pytest.raises(ValueError, match="unknown hyperparameter"):
        m.algorithm("pt-pm", utility="exp-mean")


def test_common_resets_is_the_correlated_kernels_and_is_recorded():
    """``common_resets`` needs a correlation (else an error naming it), is recorded, and gives
    the state's noise the reset columns; MCwM built on a model whose default is correlated drops
    both defaults. Fails if the flag were silently ignored."""
    m = models.get("cartpole")
    with pytest.raises(ValueError, match="common_resets"):
        models.get("acrobot", preset="paper").algorithm("pm", common_resets=True)  # uncorrelated
    with pytest.raises(ValueError, match="common_resets"):
        m.algorithm("pm", common_resets="yes")
    alg = m.algorithm("pm", common_resets=True)
    assert alg.hyperparameters["common_resets"] is True
    state = alg.init(m.policy.init(jax.random.key(0)), jax.random.key(1))
    assert state.noise.shape == (5, m.env.max_steps + 4)
    assert m.algorithm("mcwm").hyperparameters["common_resets"] is False
