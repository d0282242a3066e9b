"""Non-reversible parallel tempering (``cameo_mcmc.tempering``): exact on a known bimodal
target with a noisy estimator, the wrapped kernel step for step with one level, the DEO
index process, the ladder adaptation, and the model kernels pt-pm / pt-mcwm / pt-cameo."""

import arviz as az
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc import tempering as pt
from cameo_mcmc.kernels.pseudo_marginal import as_top_level_api as pseudo_marginal

MODES, MODE_SD, PRIOR_SD, NOISE = 4.0, 0.4, 5.0, 1.0
WEIGHTS = (0.3, 0.7)  # unequal: a sampler that splits its chains evenly between the modes is wrong


def _log_f(x):
    """The mixture 0.3 N(-4, 0.4^2) + 0.7 N(4, 0.4^2) (unnormalised), x of shape [1]."""
    z = (x[0] - jnp.array([-MODES, MODES])) / MODE_SD
    return jax.nn.logsumexp(jnp.log(jnp.array(WEIGHTS)) - 0.5 * z**2)


def _log_terms(key, x, n=4):
    """ell_i = log f(x) + s eps_i - s^2/2: mean_i exp(ell_i) is unbiased for f(x); at
    level beta, mean exp(beta ell) is unbiased for f(x)^beta times a constant."""
    eps = jax.random.normal(key, (n,))
    return _log_f(x) + NOISE * eps - NOISE**2 / 2


def _log_prior(x):
    return -0.5 * jnp.sum((x / PRIOR_SD) ** 2)


def _truth():
    """Moments of the cold target p(x) f(x) by quadrature."""
    grid = np.linspace(-12, 12, 200001)
    z = np.stack([(grid + MODES) / MODE_SD, (grid - MODES) / MODE_SD])
    dens = (np.asarray(WEIGHTS)[:, None] * np.exp(-0.5 * z**2)).sum(0) * np.exp(-0.5 * (grid / PRIOR_SD) ** 2)
    dens /= dens.sum()
    return {"x": (dens * grid).sum(), "x2": (dens * grid**2).sum(), "right": dens[grid > 0].sum()}


def _z(draws, truth):
    est = draws.mean()
    mcse = float(az.mcse(az.convert_to_dataset(draws[None] if draws.ndim == 1 else draws)).to_array().values.squeeze())
    return (est - truth) / mcse


def test_bimodal_target_exact_where_a_single_pm_chain_is_stuck():
    """The cold replicas of NRPT over the exact PM kernel match the moments and the unequal mode
    masses of a bimodal target (MCSE z-tests; all chains start in the lighter mode), while
    single PM chains with the same number
    of estimator calls never leave the mode they start in. Fails on a swap that moves theta
    but leaves the stored per-episode terms with the level (|z| about 5 on the mean and the
    right mode's mass: the planted bug below). A swap that carries the terms but not the
    level's re-tempered log-estimate moved the mean by z 2.6 only: this test does not catch
    that one."""
    betas = np.array([0.01, 0.03, 0.1, 0.3, 0.6, 1.0])
    K, C, S, burn = len(betas), 16, 3000, 500
    algo = pt.as_top_level_api(_log_terms, 1.0, betas, logprior_fn=_log_prior)
    x0 = jnp.full((C, 1), -MODES)
    res = cm.sample(algo, jax.random.key(0), num_chains=C, num_steps=S, initial_positions=x0, progress=False)
    x = np.asarray(res.positions)[:, burn:, 0]
    truth = _truth()
    for name, draws in (("x", x), ("x2", x**2), ("right", (x > 0).astype(float))):
        z = _z(draws, truth[name])
        assert abs(z) < 4.0, (name, draws.mean(), truth[name], z)
    assert 0.1 < np.asarray(res.infos.swap_rate).mean() < 1.0
    assert int(np.asarray(res.infos.round_trips)[:, -1].sum()) > 0

    single = pseudo_marginal(lambda k, x: jax.nn.logsumexp(_log_terms(k, x)) - jnp.log(4.0), 1.0,
                             logprior_fn=_log_prior)
    one = cm.sample(single, jax.random.key(1), num_chains=C, num_steps=S * K, initial_positions=x0,
                    progress=False)
    assert float((np.asarray(one.positions)[..., 0] > 0).mean()) == 0.0


def test_one_level_is_the_wrapped_kernel_step_for_step():
    """betas = [1]: the wrapper's chain is the pseudo-marginal chain of log U = log-mean-exp
    of the same terms, under the same keys (fails if the cold level's key is not the step's
    key, or if the tempered estimate at beta = 1 is not the wrapped estimator's). Up to float32
    rounding: the level's proposal sd is sigma times its scale (1 here), a product the plain
    kernel does not compute, so the two programs may round a position 1 ulp apart."""
    algo = pt.as_top_level_api(_log_terms, 0.8, [1.0], logprior_fn=_log_prior)
    plain = pseudo_marginal(lambda k, x: jax.nn.logsumexp(_log_terms(k, x)) - jnp.log(4.0), 0.8,
                            logprior_fn=_log_prior)
    x0 = jnp.zeros((3, 1))
    a = cm.sample(algo, jax.random.key(5), num_chains=3, num_steps=200, initial_positions=x0, progress=False)
    b = cm.sample(plain, jax.random.key(5), num_chains=3, num_steps=200, initial_positions=x0, progress=False)
    np.testing.assert_array_equal(np.asarray(a.infos.is_accepted), np.asarray(b.infos.is_accepted))
    np.testing.assert_allclose(np.asarray(a.positions), np.asarray(b.positions), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(a.infos.cold.proposal_log_estimate),
                               np.asarray(b.infos.proposal_log_estimate), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("kernel", ["pm", pytest.param("mcwm", marks=pytest.mark.slow),
                                    pytest.param("cameo", marks=pytest.mark.slow)])
def test_one_level_model_kernels_match_the_plain_kernels(kernel):
    """pt-pm / pt-mcwm / pt-cameo with one level reproduce pm / mcwm / cameo on the cliff,
    positions and env steps, step for step (curiosity on for cameo): the tempered kernels
    are the plain ones at beta = 1, not copies that drift (up to the float32 rounding of the
    level's sd, sigma times its scale 1)."""
    model = models.get("cliff")
    hyper = {"num_episodes": 4}
    if kernel == "cameo":  # pt-cameo tempers the paper's per-chain Phi kernel: name it on both sides
        hyper["curiosity"] = {"aggregation": "standardised"}
    a = cm.sample(pt.tempered(model, kernel, betas=[1.0], **hyper), jax.random.key(3), num_chains=2,
                  num_steps=15, progress=False)
    b = cm.sample(model.algorithm(kernel, **hyper), jax.random.key(3), num_chains=2, num_steps=15,
                  progress=False)
    np.testing.assert_allclose(np.asarray(a.positions), np.asarray(b.positions), rtol=1e-5, atol=1e-6)
    from cameo_mcmc.diagnostics.inference_data import env_steps

    np.testing.assert_array_equal(env_steps(a.infos), env_steps(b.infos))


def test_deo_index_process_is_ballistic():
    """With every swap accepted (a constant target), the deterministic even/odd rounds move
    a replica one level per step from one end to the other (non-reversible), so every
    replica completes a round trip every 2K steps; a reversible or mis-paired scheme
    diffuses and completes far fewer. Also: the index is always a permutation."""
    K, S = 4, 16 * 4
    algo = pt.as_top_level_api(lambda k, x: jnp.zeros(3), 1.0, pt.ladder(K, 0.1))
    res = cm.sample(algo, jax.random.key(0), num_chains=1, num_steps=S, initial_positions=jnp.zeros((1, 1)),
                    progress=False)
    index = np.asarray(res.infos.index)[0]
    assert all(sorted(row) == list(range(K)) for row in index)
    np.testing.assert_array_equal(np.asarray(res.infos.swap_rate), 1.0)
    level_of_0 = [int(np.where(row == 0)[0][0]) for row in index[:K - 1]]
    assert level_of_0 == list(range(1, K))  # replica 0 climbs one level per step
    assert int(np.asarray(res.infos.round_trips)[0, -1]) >= K * (S // (2 * K) - 1)


def test_equalise_inverts_the_communication_barrier():
    """Lambda = [0, 0.9, 1.0] on betas [0, 0.5, 1]: the middle level goes where Lambda = 0.5,
    beta = 0.5 * 0.5 / 0.9 (an inverted interpolation would put it at 0.45 or 0.95)."""
    new = pt.equalise([0.0, 0.5, 1.0], [0.9, 0.1])
    np.testing.assert_allclose(new, [0.0, 0.25 / 0.9, 1.0], rtol=1e-6)
    assert pt.communication_barrier([0.0, 0.5, 1.0], [0.9, 0.1])[-1] == pytest.approx(1.0)
    five = pt.equalise(pt.ladder(8), np.full(7, 0.3), num_levels=5)
    assert len(five) == 5 and five[-1] == 1.0 and np.all(np.diff(five) > 0)


def test_adapt_returns_a_ladder_and_states_on_it():
    """``adapt`` re-spaces the ladder and hands back chains whose stored estimates are at
    the new betas (a state left at the old betas would make the sampling run's first swaps
    and local moves use the wrong target)."""
    model = models.get("cliff")
    a = pt.adapt(model, jax.random.key(0), kernel="pm", num_chains=2, num_levels=4, rounds=2,
                 num_steps=5, num_episodes=4)
    assert len(a.betas) == 4 and a.betas[-1] == 1.0 and a.env_steps > 0 and len(a.history) == 2
    np.testing.assert_allclose(np.asarray(a.state.betas), np.broadcast_to(a.betas, (2, 4)), rtol=1e-6)
    terms = np.asarray(a.state.replicas.aux[1])  # [chain, level, N]
    # the estimator's definition in float64, log mean_i exp(beta ell_i), at the *new* betas
    want = np.log(np.mean(np.exp(a.betas[None, :, None] * terms.astype(np.float64)), axis=-1))
    np.testing.assert_allclose(np.asarray(a.state.replicas.log_estimate), want, rtol=1e-5, atol=1e-5)
    algo = pt.tempered(model, "pm", betas=a.betas, num_episodes=4)
    res = cm.sample(algo, jax.random.key(1), num_chains=2, num_steps=5, initial_state=a.state, progress=False)
    assert np.asarray(res.infos.swap_rate).shape == (2, 5, 3)


def test_bad_ladders_and_options():
    """Ladders that do not end at 1, are not increasing, or put a flat prior at beta = 0
    are refused up front, with the option named."""
    model = models.get("cliff")
    with pytest.raises(ValueError, match="betas"):
        pt.tempered(model, "pm", betas=[0.5, 0.9])
    with pytest.raises(ValueError, match="betas"):
        pt.tempered(model, "pm", betas=[0.5, 0.2, 1.0])
    flat = models.get("cliff", prior="flat")
    with pytest.raises(ValueError, match="improper"):
        pt.tempered(flat, "pm", betas=[0.0, 1.0])
    pt.tempered(flat, "pm", betas=[0.0, 1.0], reference="normal:1")
    pt.tempered(model, "pm", betas=[0.0, 1.0])  # the cliff's default prior is proper: beta_1 = 0 is its own level
    with pytest.raises(ValueError, match="kernel"):
        pt.tempered(model, "hmc")
    with pytest.raises(ValueError, match="num_levels"):
        pt.ladder(0)


@pytest.mark.slow
def test_reference_path_prices_each_level():
    """With a reference q, level k's stored log-prior is log p + (1 - beta_k)^a log q at the
    replica's theta, after init and after swaps (a swap that kept the sender's prior term,
    or a power applied to beta instead of 1 - beta, fails)."""
    from cameo_mcmc.kernels.priors import as_log_prior

    model = models.get("cliff")
    q = as_log_prior("normal:1")
    for power in (1.0, 2.0):
        algo = pt.tempered(model, "pm", betas=[0.0, 0.3, 1.0], reference="normal:1", reference_power=power,
                           num_episodes=2)
        res = cm.sample(algo, jax.random.key(0), num_chains=2, num_steps=6, progress=False)
        st = res.final_state
        theta = np.asarray(st.replicas.position)  # [chain, level, D]
        want = (1.0 - np.asarray(st.betas)) ** power * np.asarray(jax.vmap(jax.vmap(q))(theta))
        np.testing.assert_allclose(np.asarray(st.replicas.log_prior), want, rtol=1e-5, atol=1e-5)
        assert np.asarray(res.infos.swap_accepted).any()


@pytest.mark.slow
def test_pt_cameo_keeps_phi_with_its_level():
    """pt-cameo: a swap moves (theta, episodes) and leaves each level's Phi where it is.
    With Phi frozen from the start (freeze_after=0), level k's Phi after many swaps is still
    level k's initial Phi; a wrapper that moved Phi with the replica would have permuted
    them. The swap log-ratio is scored with each level's own Phi (finite rates in (0, 1])."""
    model = models.get("gridworld")
    algo = pt.tempered(model, "cameo", betas=[0.05, 0.3, 1.0], num_episodes=3, freeze_after=0)
    res = cm.sample(algo, jax.random.key(2), num_chains=2, num_steps=12, progress=False)
    assert np.asarray(res.infos.swap_accepted).any()
    moved = np.asarray(res.infos.index)[:, -1]
    assert (moved != np.arange(3)).any()  # replicas did change levels
    from cameo_mcmc.sampling.driver import initial_states

    init_state = initial_states(algo, jax.random.key(2), num_chains=2)  # the states the run started from
    for a, b in zip(jax.tree.leaves(init_state.replicas.curiosity.params),
                    jax.tree.leaves(res.final_state.replicas.curiosity.params)):
        # (allclose: the init inside the compiled program rounds a little differently)
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-7)
    rate = np.asarray(res.infos.swap_rate)
    assert np.isfinite(rate).all() and (rate >= 0).all() and (rate <= 1).all()


def test_level_scales_keep_the_target_and_scale_the_moves():
    """Per-level proposal scales (``rescale``; what ``adapt(level_acceptance=...)`` sets) leave
    every level's target alone: with the hot levels' moves 3x wider and the cold one's 0.5x,
    the cold replicas still match the bimodal target's moments (MCSE z-tests), and a level's
    local acceptance falls as its scale grows. Fails if a level used another level's scale, or
    a scale entered the acceptance ratio."""
    betas = np.array([0.01, 0.03, 0.1, 0.3, 0.6, 1.0])
    C, S, burn = 16, 3000, 500
    algo = pt.as_top_level_api(_log_terms, 1.0, betas, logprior_fn=_log_prior)
    x0 = jnp.full((C, 1), -MODES)
    scales = np.array([3.0, 3.0, 3.0, 1.0, 1.0, 0.5])
    start = pt.rescale(jax.vmap(algo.init)(x0, jax.random.split(jax.random.key(2), C)), scales)
    res = cm.sample(algo, jax.random.key(3), num_chains=C, num_steps=S, initial_state=start, progress=False)
    np.testing.assert_array_equal(np.asarray(res.final_state.scales), np.broadcast_to(scales, (C, 6)))
    x = np.asarray(res.positions)[:, burn:, 0]
    truth = _truth()
    for name, draws in (("x", x), ("x2", x**2), ("right", (x > 0).astype(float))):
        z = _z(draws, truth[name])
        assert abs(z) < 4.0, (name, draws.mean(), truth[name], z)
    plain = cm.sample(algo, jax.random.key(3), num_chains=C, num_steps=300, initial_positions=x0, progress=False)
    acc_scaled = np.asarray(res.infos.level_acceptance_rate).mean(axis=(0, 1))
    acc_plain = np.asarray(plain.infos.level_acceptance_rate).mean(axis=(0, 1))
    assert acc_scaled[-1] > acc_plain[-1] and np.all(acc_scaled[:3] < acc_plain[:3]), (acc_scaled, acc_plain)
    with pytest.raises(ValueError, match="scales"):
        pt.rescale(start, [1.0, 2.0])


def test_adapt_moves_each_level_scale_toward_the_target_acceptance():
    """``adapt(level_acceptance=A)``: after a round, a level whose acceptance was above A has a
    larger scale, one below A a smaller, by ``scale_update``'s rule, and the state handed to
    the sampling run carries them. Fails on a flipped sign, scales attached to the wrong
    levels, or scales left out of the state (they would silently reset to 1). The expected
    scales are the documented rule computed here in numpy: log s += 2 (a - A), in bounds."""
    from cameo_mcmc.sampling.ladder_adaptation import SCALE_BOUNDS

    def scale_update(scales, acceptance, target):  # the rule as documented, not the code's function
        return np.clip(np.exp(np.log(scales) + 2.0 * (np.asarray(acceptance) - target)), *SCALE_BOUNDS)

    model = models.get("cliff")
    a = pt.adapt(model, jax.random.key(0), kernel="pm", num_chains=2, num_levels=4, rounds=2,
                 num_steps=5, num_episodes=4, level_acceptance=0.3)
    first, second = a.history
    np.testing.assert_allclose(first["scales"], 1.0)
    want = scale_update(first["scales"], first["acceptance"], 0.3)
    np.testing.assert_allclose(second["scales"], want, rtol=1e-6)
    acc = np.asarray(first["acceptance"])
    assert np.all((np.asarray(want) > 1) == (acc > 0.3))
    np.testing.assert_allclose(a.scales, scale_update(want, second["acceptance"], 0.3), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(a.state.scales), np.broadcast_to(a.scales, (2, 4)), rtol=1e-6)
    plain = pt.adapt(model, jax.random.key(0), kernel="pm", num_chains=2, num_levels=4, rounds=1,
                     num_steps=5, num_episodes=4)
    np.testing.assert_array_equal(plain.scales, 1.0)
    with pytest.raises(ValueError, match="level_acceptance"):
        pt.adapt(model, jax.random.key(0), kernel="pm", num_chains=2, num_levels=4, rounds=1,
                 num_steps=5, num_episodes=4, level_acceptance=1.5)


def test_planted_bug_a_swap_that_leaves_the_estimates_behind_breaks_the_mode_masses():
    """The bimodal test catches a swap that moves theta to the other level but leaves the
    stored per-episode terms (the estimates' auxiliary variables) with the level: the extended
    target is broken and the cold level's moments or mode masses leave their truth."""
    from cameo_mcmc.kernels import parallel_tempering, replicas

    real = replicas.pseudo_marginal_replica

    def leaky(*a, **k):
        rep = real(*a, **k)

        def settle(moving, resident, beta):  # theta moves, the estimate's terms stay behind
            return rep.settle(moving._replace(aux=resident.aux), resident, beta)

        return rep._replace(settle=settle)

    betas = np.array([0.01, 0.03, 0.1, 0.3, 0.6, 1.0])
    C, S, burn = 16, 3000, 500
    x0 = jnp.full((C, 1), -MODES)
    truth = _truth()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(parallel_tempering, "pseudo_marginal_replica", leaky)
        algo = pt.as_top_level_api(_log_terms, 1.0, betas, logprior_fn=_log_prior)
        res = cm.sample(algo, jax.random.key(0), num_chains=C, num_steps=S, initial_positions=x0, progress=False)
    x = np.asarray(res.positions)[:, burn:, 0]
    zs = [abs(_z(d, truth[n])) for n, d in (("x", x), ("x2", x**2), ("right", (x > 0).astype(float)))]
    assert max(zs) > 4.0, zs
