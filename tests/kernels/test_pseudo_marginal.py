"""The generic pseudo-marginal kernel on known targets (MCSE z-tests with ArviZ ESS)."""

import arviz as az
import blackjax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm

# |z| bound per statistic: two-sided p = 0.003, so five statistics in one test raise a false
# alarm ~1.3 % of the seeds (2.33 did ~8 %: it failed once the estimator keys moved to their
# own stream); the bugs these tests guard against give z > 5.
Z = 3.0
MEAN = np.array([1.0, -0.5])
COV = np.array([[1.0, 0.8], [0.8, 2.0]])
PREC = np.linalg.inv(COV)


def noisy(logpdf, log_sd):
    """Unbiased estimator of exp(logpdf): multiplicative log-normal noise with mean 1."""

    def log_estimate(key, x):
        return logpdf(x) + log_sd * jax.random.normal(key) - 0.5 * log_sd**2

    return log_estimate


def run(algorithm, x0, chains, steps, seed=0):
    return cm.sample(algorithm, jax.random.key(seed), num_chains=chains, num_steps=steps,
                     initial_positions=jnp.broadcast_to(jnp.asarray(x0, jnp.float32), (chains, len(x0))),
                     progress=False)


def z_scores(draws):
    """|estimate - truth| / MCSE for the means, variances and covariance of a 2-D chain."""
    x = np.asarray(draws, np.float64)  # [chain, draw, 2]
    d = x - MEAN
    funcs = {
        "mean0": x[..., 0], "mean1": x[..., 1],
        "var0": d[..., 0] ** 2, "var1": d[..., 1] ** 2, "cov01": d[..., 0] * d[..., 1],
    }
    truth = {"mean0": MEAN[0], "mean1": MEAN[1], "var0": COV[0, 0], "var1": COV[1, 1], "cov01": COV[0, 1]}
    return {k: abs(v.mean() - truth[k]) / float(az.mcse(v, method="mean")) for k, v in funcs.items()}


def test_exact_kernel_recovers_a_correlated_gaussian_under_heavy_noise():
    alg = cm.pseudo_marginal(noisy(gauss_logpdf_jax, 1.0), jnp.array([1.2, 1.6]))
    res = run(alg, MEAN, chains=16, steps=20_000)
    draws = res.positions[:, 2000:]
    z = z_scores(draws)
    assert max(z.values()) < Z, z
    rho = np.corrcoef(np.asarray(draws).reshape(-1, 2).T)[0, 1]
    assert abs(rho - 0.8 / np.sqrt(2.0)) < 0.05
    ess = az.ess(np.asarray(draws[..., 0]))
    assert float(ess) > 1000, "the z-test needs a real sample"


def gauss_logpdf_jax(x):
    d = x - jnp.asarray(MEAN, jnp.float32)
    return -0.5 * d @ jnp.asarray(PREC, jnp.float32) @ d


def _std_normal(x):
    return -0.5 * jnp.sum(x**2)


def test_mcwm_is_biased_at_high_noise_and_exact_is_not():
    """N(0, 1) with log-noise sd 1: exact variance ~1.0, MCwM's ~1.5 (the known bias)."""
    est = noisy(_std_normal, 1.0)
    out = {}
    for refresh in (False, True):
        alg = cm.pseudo_marginal(est, 1.5, refresh_current=refresh)
        res = run(alg, [0.0], chains=16, steps=20_000, seed=1)
        x2 = np.asarray(res.positions[:, 2000:, 0], np.float64) ** 2
        out[refresh] = (x2.mean(), float(az.mcse(x2, method="mean")))
    exact, mcwm = out[False], out[True]
    assert abs(exact[0] - 1.0) / exact[1] < Z, exact
    assert (mcwm[0] - 1.0) / mcwm[1] > 5, mcwm  # over-dispersed well beyond its MCSE
    assert 1.3 < mcwm[0] < 1.8


def test_the_z_test_catches_a_kernel_that_keeps_the_old_estimate_after_acceptance():
    """A classic bug: accept the new point but keep the old point's estimate."""
    est = noisy(_std_normal, 1.0)
    good = cm.pseudo_marginal(est, 1.5)

    def buggy_step(key, state):
        new_state, info = good.step(key, state)
        return new_state._replace(log_estimate=state.log_estimate), info

    bug = blackjax.base.SamplingAlgorithm(good.init, buggy_step)
    res = run(bug, [0.0], chains=16, steps=20_000, seed=1)
    x2 = np.asarray(res.positions[:, 2000:, 0], np.float64) ** 2
    assert abs(x2.mean() - 1.0) / float(az.mcse(x2, method="mean")) > 5


@pytest.mark.parametrize("sigma", [0.7, jnp.array([0.5, 1.1])])
def test_zero_variance_estimator_gives_the_blackjax_rmh_chain(sigma):
    logdensity = gauss_logpdf_jax
    ours = cm.pseudo_marginal(lambda key, x: logdensity(x), sigma)
    ref = blackjax.additive_step_random_walk.normal_random_walk(logdensity, sigma)
    x0 = jnp.array([0.3, -0.2])
    s_ours, s_ref = ours.init(x0, jax.random.key(9)), ref.init(x0)
    step_o, step_r = jax.jit(ours.step), jax.jit(ref.step)
    accepted = 0
    for k in jax.random.split(jax.random.key(4), 300):
        s_ours, i_o = step_o(k, s_ours)
        s_ref, i_r = step_r(k, s_ref)
        np.testing.assert_array_equal(s_ours.position, s_ref.position)
        assert bool(i_o.is_accepted) == bool(i_r.is_accepted)
        accepted += int(i_o.is_accepted)
    assert 30 < accepted < 290  # the comparison saw both accepts and rejects


def test_nonfinite_estimates_are_rejected_and_counted():
    def est(key, x):  # NaN on the right half-line, a proper density elsewhere
        return jnp.where(x[0] > 0.5, jnp.nan, _std_normal(x))

    res = run(cm.pseudo_marginal(est, 1.0), [0.0], chains=4, steps=2000)
    info = res.infos
    assert (np.asarray(res.positions) <= 0.5).all()
    nonfinite = np.asarray(info.is_nonfinite)
    assert nonfinite.sum() > 100
    assert not np.asarray(info.is_accepted)[nonfinite].any()
    assert (np.asarray(info.acceptance_rate)[nonfinite] == 0).all()


def test_exact_mode_never_reestimates_the_current_point():
    calls = []
    alg = cm.pseudo_marginal(noisy(_std_normal, 0.5), 1.0)
    s = alg.init(jnp.zeros(1), jax.random.key(0))
    for k in jax.random.split(jax.random.key(1), 50):
        new, info = alg.step(k, s)
        # The test compared against the stored estimate, untouched.
        assert float(info.current_log_estimate) == float(s.log_estimate)
        if not bool(info.is_accepted):
            assert float(new.log_estimate) == float(s.log_estimate)
        else:
            assert float(new.log_estimate) == float(info.proposal_log_estimate)
        calls.append(int(info.num_estimates))
        s = new
    assert set(calls) == {1}


def test_logprior_enters_the_ratio():
    """Flat likelihood, N(0, 1) as the prior: the chain samples the prior."""
    alg = cm.pseudo_marginal(lambda k, x: jnp.float32(0.0), 1.5, logprior_fn=_std_normal)
    res = run(alg, [0.0], chains=8, steps=10_000, seed=3)
    x = np.asarray(res.positions[:, 1000:, 0], np.float64)
    assert abs(x.mean()) / float(az.mcse(x, method="mean")) < Z
    assert abs((x**2).mean() - 1) / float(az.mcse(x**2, method="mean")) < Z


@pytest.mark.parametrize("sigma", [0.0, -1.0, float("nan"), [0.5, 0.0]])
def test_bad_sigma(sigma):
    with pytest.raises(ValueError, match="sigma"):
        cm.pseudo_marginal(lambda k, x: 0.0, sigma)


def test_bad_estimator():
    with pytest.raises(ValueError, match="log_estimate_fn"):
        cm.pseudo_marginal(None, 1.0)


def test_non_finite_starts_fail_with_the_cause_named():
    """A NaN initial position used to be accepted and a NaN initial estimate froze the chain
    without a word; both are now ValueErrors naming the cause (and the chains)."""
    est = noisy(_std_normal, 0.5)
    alg = cm.pseudo_marginal(est, 1.0)
    with pytest.raises(ValueError, match="initial_positions has NaN"):
        cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=3,
                  initial_positions=jnp.array([[0.0], [jnp.nan]]), progress=False)
    nan_at_pos = cm.pseudo_marginal(lambda k, x: jnp.where(x[0] > 5, jnp.nan, est(k, x)), 1.0)
    with pytest.raises(ValueError, match=r"chains \[1\] started where the log-estimate"):
        cm.sample(nan_at_pos, jax.random.key(0), num_chains=2, num_steps=3,
                  initial_positions=jnp.array([[0.0], [6.0]]), progress=False)
    with pytest.raises(ValueError, match="never moves"):
        nan_at_pos.init(jnp.array([6.0]), jax.random.key(0))


def test_non_finite_current_estimates_are_counted():
    """MCwM re-estimates the current point: a NaN there rejects the step and is now counted
    (``current_nonfinite``), where before only the proposal's were."""
    est = noisy(_std_normal, 0.5)
    flaky = lambda k, x: jnp.where(jax.random.uniform(jax.random.fold_in(k, 9)) < 0.2, jnp.nan, est(k, x))  # noqa: E731
    alg = cm.pseudo_marginal(flaky, 1.0, refresh_current=True)
    res = cm.sample(alg, jax.random.key(1), num_chains=2, num_steps=200,
                    initial_positions=jnp.zeros((2, 1)), progress=False)
    cur_bad = np.asarray(res.infos.current_nonfinite)
    assert 0.1 < cur_bad.mean() < 0.3
    assert not np.asarray(res.infos.is_accepted)[cur_bad].any()


def test_sigma_matrix_is_a_scale_matrix_as_in_blackjax():
    """A matrix sigma is BlackJAX's scale S (moves S z, covariance S S^T), as the docstring
    now says; it was documented as a covariance and validated as one (a lower-triangular
    Cholesky factor whose symmetric part is indefinite was refused). The empirical move
    covariance is S S^T, not S; a singular or non-square S is refused."""
    S = jnp.array([[1.0, 0.0], [3.0, 1.0]])  # symmetric part indefinite, a valid factor
    alg = cm.pseudo_marginal(lambda k, x: 0.0, S)  # flat target: every move accepted
    st = alg.init(jnp.zeros(2), jax.random.key(0))
    moves = jax.vmap(lambda k: alg.step(k, st)[0].position)(jax.random.split(jax.random.key(1), 20000))
    np.testing.assert_allclose(np.cov(np.asarray(moves).T), np.asarray(S @ S.T), atol=0.25)
    for bad in (jnp.array([[1.0, 2.0], [2.0, 4.0]]), jnp.ones((2, 3))):
        with pytest.raises(ValueError, match="scale matrix"):
            cm.pseudo_marginal(lambda k, x: 0.0, bad)


# Correlated PM on a latent-variable model: y | x, w ~ N(x + w, 1), w ~ N(0, S_W^2), so
# p(y | x) = N(y; x, 1 + S_W^2); with x ~ N(0, 1) the posterior is N(y / (V + 1), V / (V + 1)),
# V = 1 + S_W^2. The estimator averages N(y; x + S_W z_i, 1) over the noise z (n draws).
Y, S_W, N_Z = 1.5, 2.0, 4
V = 1.0 + S_W**2


def _latent_estimator(key, x, noise):
    d = Y - x[0] - S_W * noise
    return jax.scipy.special.logsumexp(-0.5 * d**2) - jnp.log(N_Z) - 0.5 * jnp.log(2 * jnp.pi)


def test_correlated_kernel_recovers_the_latent_variable_posterior():
    """MCSE z-tests of the posterior mean and variance at rho = 0.9 and 0.99 (guards a noise
    move that is not reversible w.r.t. N(0, I), e.g. u' = u + sqrt(1 - rho^2) eps: z ~ 20; an
    accepted point that keeps its old noise sticks and fails the ESS check, 360 < 1000), and
    the correlation's purpose: the spread of the log-ratio at a fixed x shrinks as rho -> 1."""
    prior = lambda x: -0.5 * jnp.sum(x**2)  # noqa: E731
    mean, var = Y / (V + 1), V / (V + 1)
    for rho in (0.9, 0.99):
        alg = cm.pseudo_marginal(_latent_estimator, 1.5, logprior_fn=prior, correlation=rho,
                                 noise_shape=(N_Z,))
        res = run(alg, [0.0], chains=16, steps=10_000, seed=2)
        x = np.asarray(res.positions[:, 1000:, 0], np.float64)
        for f, truth in ((x, mean), ((x - mean) ** 2, var)):
            z = abs(f.mean() - truth) / float(az.mcse(f, method="mean"))
            assert z < Z, (rho, truth, f.mean(), z)
        assert float(az.ess(x)) > 1000
    # The kernel's own log-ratio of the estimates with x' ~ x (sigma tiny): with fresh noise
    # (rho = 0) it is the estimator's noise, with the kernel's correlated move at 0.99 a fraction.
    sd = {}
    for rho in (0.0, 0.99):
        alg = cm.pseudo_marginal(_latent_estimator, 1e-4, logprior_fn=prior, correlation=rho, noise_shape=(N_Z,))
        infos = run(alg, [0.0], chains=8, steps=300, seed=3).infos
        sd[rho] = float(np.std(np.asarray(infos.proposal_log_estimate) - np.asarray(infos.current_log_estimate)))
    assert sd[0.99] < 0.2 * sd[0.0], sd


def test_correlation_options_are_checked():
    with pytest.raises(ValueError, match=r"correlation must be a number in \[0, 1\)"):
        cm.pseudo_marginal(_latent_estimator, 1.0, correlation=1.0, noise_shape=(2,))
    with pytest.raises(ValueError, match="needs noise_shape"):
        cm.pseudo_marginal(_latent_estimator, 1.0, correlation=0.5)
    with pytest.raises(ValueError, match="exact kernel"):
        cm.pseudo_marginal(_latent_estimator, 1.0, correlation=0.5, noise_shape=(2,), refresh_current=True)
    with pytest.raises(ValueError, match="exact kernel"):
        cm.mcwm(cm.models.get("gridworld"), correlation=0.5)
