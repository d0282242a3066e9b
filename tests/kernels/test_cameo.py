"""The paper's CAMEO kernel (one Phi per chain inside R): reductions, the frozen-Phi exact
chain, the bootstrap, robustness. On the grids' default preset ``cm.cameo`` builds the novelty
kernel (tests/kernels/test_novelty_cameo.py) unless the paper's Phi or one of its options is
given, as here."""

import warnings
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc.episodes import curiosity as cur
from cameo_mcmc import models
from cameo_mcmc.episodes.estimators import log_mean_exp_utility


def run(alg, chains=3, steps=25, seed=0):
    return cm.sample(alg, jax.random.key(seed), num_chains=chains, num_steps=steps, progress=False)


@pytest.mark.parametrize("curiosity", [None, cur.Curiosity()])
def test_mu_one_reduces_to_mcwm_under_the_same_keys(curiosity):
    m = models.get("cartpole")
    a = run(cm.cameo(m, mu=1.0, curiosity=curiosity, num_episodes=5))
    b = run(cm.mcwm(m, num_episodes=5, utility="mean-exp"))  # CAMEO's utility is the paper's
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.infos.is_accepted, b.infos.is_accepted)
    assert bool(np.asarray(a.infos.is_accepted).any()) and not bool(np.asarray(a.infos.is_accepted).all())
    np.testing.assert_allclose(a.infos.proposal_log_estimate, b.infos.proposal_log_estimate, rtol=1e-6)


@pytest.mark.parametrize("preset, extra, mu, lam, aggregation", [
    ("paper", {}, 0.3, 0.7, "mean"),  # Eq. 5: R = mu G + (1 - mu) L
    ("default", dict(curiosity_weight=0.4, curiosity=dict(aggregation="sum")), 1.0, 0.4, "sum"),
])
def test_frozen_phi_is_the_exact_pseudo_marginal_chain_on_a_fixed_target(preset, extra, mu, lam, aggregation):
    """freeze_after=0 + refresh_current=False: the generic exact kernel with L from Phi_0 and
    R = mu G + lambda L. Fails if curiosity_weight were ignored (lambda = 1 - mu), if the
    aggregation differed between kernel and Phi, or if a frozen chain moved its target."""
    m = models.get("gridworld", preset=preset)
    hyper = dict(mu=mu, temperature=2.0, num_episodes=6, **extra)
    alg = cm.cameo(m, freeze_after=0, refresh_current=False, **hyper)
    x0 = m.policy.init(jax.random.key(1))
    state = alg.init(x0, jax.random.key(2))
    phi0 = state.curiosity
    cfg = cur.Curiosity(aggregation=aggregation)

    def log_estimate(key, theta):
        traj = cm.rollout(m.env, m.policy, theta, key, 6)
        R = mu * traj.returns(1.0) + lam * cur.errors(cfg, phi0, traj, 4)
        return log_mean_exp_utility(R, 2.0)

    ref = cm.pseudo_marginal(log_estimate, m.defaults["sigma"], logprior_fn=m.log_prior)
    # The reference starts where CAMEO starts: at x0 with the estimate of CAMEO's own episodes.
    start = log_mean_exp_utility(mu * state.trajectories.returns() + lam * cur.errors(cfg, phi0, state.trajectories, 4),
                                 2.0)
    ref_state = ref.init(x0, jax.random.key(0))._replace(log_estimate=jnp.asarray(start, jnp.float32))
    step_c, step_r = jax.jit(alg.step), jax.jit(ref.step)
    moves = 0
    for k in jax.random.split(jax.random.key(3), 40):
        state, ic = step_c(k, state)
        ref_state, ir = step_r(k, ref_state)
        np.testing.assert_array_equal(state.position, ref_state.position)
        np.testing.assert_allclose(ic.current_log_estimate, ir.current_log_estimate, rtol=1e-5)
        moves += int(ic.is_accepted)
        assert not bool(ic.curiosity_trained)
    for a, b in zip(jax.tree.leaves(state.curiosity.params), jax.tree.leaves(phi0.params)):
        np.testing.assert_array_equal(a, b)  # Phi never moved
    assert moves > 0


def test_phi_learns_and_moves_the_target_when_not_frozen():
    """Phi trains every step (its loss falls), and the target moves with it: a chain that keeps
    its point and its stored episodes (a rejection, exact PM) sees that point's estimate change
    from one step to the next, where with Phi frozen it stays put to the bit. Fails if Phi's
    update never reached the scoring (a "learning" Phi that changes nothing)."""
    m = models.get("cliff")
    hyper = dict(num_episodes=5, curiosity=dict(aggregation="standardised"), refresh_current=False)
    res = run(m.algorithm("cameo-paper", **hyper), chains=2, steps=20)
    assert np.asarray(res.infos.curiosity_trained).all()
    loss = np.asarray(res.infos.curiosity_loss)
    assert np.isfinite(loss).all() and loss[:, -5:].mean() < loss[:, :2].mean()
    assert int(res.final_state.curiosity.num_updates[0]) == 20 * 5
    for hyper_extra, moves in ((dict(), True), (dict(freeze_after=0), False)):
        r = run(m.algorithm("cameo-paper", **hyper, **hyper_extra), chains=2, steps=20)
        kept = ~np.asarray(r.infos.is_accepted)[:, :-1]  # step k rejected: step k+1 scores the same point
        est = np.asarray(r.infos.current_log_estimate)
        changed = est[:, 1:] != est[:, :-1]
        assert kept.sum() >= 5
        assert (changed[kept].all() if moves else not changed[kept].any()), (hyper_extra, changed[kept])


def test_freeze_after_stops_training_at_step_k():
    """Training stops at step k in fact, not only in the flag: Phi's parameters, Adam's
    state, normaliser and error scale after 7 steps equal those after 12 (a kernel that
    reported trained=False but still applied updates, or kept moving the normaliser or the
    running scale, fails), and they did change during the first 7 steps."""
    m = models.get("gridworld")
    alg = cm.cameo(m, num_episodes=4, freeze_after=7, curiosity=dict(aggregation="standardised"))
    res = run(alg, chains=2, steps=12)
    trained = np.asarray(res.infos.curiosity_trained)
    assert trained[:, :7].all() and not trained[:, 7:].any()
    at7 = run(alg, chains=2, steps=7).final_state.curiosity
    at12 = res.final_state.curiosity
    for a, b in zip(jax.tree.leaves(at7), jax.tree.leaves(at12)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(np.asarray(at7.num_updates), 7 * 5)  # 5 Adam steps per MH step


def test_fused_evaluation_scores_each_point_on_its_own_episodes():
    """One batched rollout of (theta', theta) and one Phi pass over the 2N episodes: each point's
    estimate is its own episodes' R under this step's Phi, recomputed here from the episodes the
    chain stores (theta's before the step; theta''s after an accepted one). Fails if the halves
    of the fused batch were swapped (theta scored on theta''s episodes) or the fused pass
    changed L."""
    from cameo_mcmc.kernels.cameo import build_kernel, init
    from cameo_mcmc.kernels.cameo_model import configure
    m = models.get("cartpole", preset="paper")
    config, prior, _ = configure(m, num_episodes=6, refresh_current=False, curiosity=dict(aggregation="standardised"))
    lp = m.log_prior
    step = jax.jit(lambda k, s: build_kernel(config)(k, s, lp))
    state = init(config, m.policy.init(jax.random.key(4)), jax.random.key(5), lp)
    state, _ = step(jax.random.key(6), state)  # Phi has trained

    def estimate(phi, traj):
        R = config.mu * traj.returns(1.0) + config.curiosity_weight * cur.errors(config.curiosity, phi, traj, 2)
        return log_mean_exp_utility(R, config.temperature)

    accepted = 0
    for k in jax.random.split(jax.random.key(7), 30):
        new, info = step(k, state)
        np.testing.assert_allclose(info.current_log_estimate, estimate(state.curiosity, state.trajectories), rtol=1e-5)
        if bool(info.is_accepted):
            accepted += 1
            np.testing.assert_allclose(info.proposal_log_estimate, estimate(state.curiosity, new.trajectories),
                                       rtol=1e-5)
        state = new
    assert accepted >= 2


def test_no_dead_state_or_work():
    """lambda = 0 (mu = 1 under Eq. 5) builds no Phi; a refreshing kernel carries no episodes;
    pt-cameo keeps them (its swaps score them). Fails if dead state came back into the
    state, or if the tempered replica lost the episodes its swap needs."""
    m = models.get("cartpole")
    alg = cm.cameo(m, mu=1.0, curiosity=cur.Curiosity(), num_episodes=3)
    s = alg.init(m.policy.init(jax.random.key(0)), jax.random.key(1))
    assert s.curiosity is None and s.trajectories is None
    assert alg.hyperparameters["curiosity"] is None
    s = cm.cameo(m, refresh_current=True, num_episodes=3).init(m.policy.init(jax.random.key(0)), jax.random.key(1))
    assert s.curiosity is not None and s.trajectories is None
    s = cm.cameo(m, refresh_current=False, num_episodes=3).init(m.policy.init(jax.random.key(0)), jax.random.key(1))
    assert s.trajectories.obs.shape == (3, m.env.max_steps, 4)
    pt = cm.tempering.tempered(m, "cameo", num_levels=2, num_episodes=3, refresh_current=True)
    st = pt.init(m.policy.init(jax.random.key(0)), jax.random.key(1))
    assert st.replicas.trajectories.obs.shape == (2, 3, m.env.max_steps, 4)


@pytest.mark.parametrize("evaluation", ["bootstrap", "td"])
def test_bootstrap_runs_n_episodes_and_reports_ess(evaluation):
    m = models.get("cliff")
    res = run(m.algorithm("cameo-paper", evaluation=evaluation, num_episodes=8), chains=3, steps=30)
    info = res.infos
    ess = np.asarray(info.bootstrap_ess)
    assert ((ess >= 1 - 1e-4) & (ess <= 8 + 1e-4)).all()
    fb = np.asarray(info.used_fallback)
    np.testing.assert_array_equal(fb, ess < 0.5 * 8)
    # N fresh episodes for the current point, N more only where the step fell back.
    want = 8 * (np.asarray(info.current_aux.mean_length) + fb * np.asarray(info.proposal_aux.mean_length))
    np.testing.assert_allclose(np.asarray(info.env_steps), want, rtol=1e-5)
    assert 0 < fb.mean() < 1


@pytest.mark.parametrize("evaluation", ["bootstrap", pytest.param("td", marks=pytest.mark.slow)])
def test_bootstrap_ess_follows_the_proposal_distance(evaluation):
    """The IS weights' ESS is ~N when theta' is theta (sigma 1e-4: no fallback) and far below
    N for a distant proposal from the stochastic initial policy (sigma 5, first step: fallback;
    later steps can agree again, two near-deterministic policies weigh each other's episodes
    at ~1). The check "fallback == ess < 0.5 N" only restated the rule; an ESS of
    unnormalised weights, or of the wrong ratio, fails here."""
    m = models.get("cliff")
    near = run(m.algorithm("cameo-paper", evaluation=evaluation, num_episodes=8, sigma=1e-4), chains=2, steps=8).infos
    far = run(m.algorithm("cameo-paper", evaluation=evaluation, num_episodes=8, sigma=5.0), chains=2, steps=8).infos
    assert np.asarray(near.bootstrap_ess).min() > 7.9 and not np.asarray(near.used_fallback).any()
    assert (np.asarray(far.bootstrap_ess)[:, 0] < 4).all() and np.asarray(far.used_fallback)[:, 0].all()


def test_td_reports_the_curiosity_its_target_used():
    """Under evaluation="td" the proposal's log-utility uses theta's L unweighted, while the
    reported proposal_curiosity_error was the importance-weighted mean: the figure in the
    report was not the one in the MH ratio. Without fallback they are now the same number
    (the current point's mean L); the old IS-weighted figure differs."""
    m = models.get("gridworld")
    res = run(m.algorithm("cameo-paper", evaluation="td", num_episodes=8, mu=0.5), chains=3, steps=30)
    info = res.infos
    nofb = ~np.asarray(info.used_fallback)
    assert nofb.mean() > 0.15
    np.testing.assert_array_equal(np.asarray(info.proposal_aux.curiosity_error)[nofb],
                                  np.asarray(info.current_aux.curiosity_error)[nofb])


def test_nonfinite_phi_does_not_poison_the_chain():
    """A diverging Phi (learning rate 1e30, the user report) used to make every L infinite,
    every step non-finite and the acceptance 0 from the first steps on, while Phi's
    parameters stayed finite. Now Adam's steps are bounded, a blown-up L is scored without
    curiosity and resets Phi (counted, warned once), and the chain keeps accepting."""
    m = models.get("gridworld")
    alg = m.algorithm("cameo-paper", num_episodes=4, mu=0.2, curiosity=dict(learning_rate=1e30, train_steps=3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = run(alg, chains=2, steps=40)
    for leaf in jax.tree.leaves(res.final_state.curiosity.params):
        assert np.isfinite(np.asarray(leaf)).all()
    info = res.infos
    assert np.isfinite(np.asarray(info.proposal_log_estimate)).mean() > 0.9
    assert np.asarray(info.is_accepted)[:, 20:].mean() > 0.05
    assert np.isfinite(np.asarray(res.positions)).all()


def test_forced_blow_up_resets_phi_and_acceptances_continue():
    """max_error tiny: every step's L counts as blown up. Each step is then scored on G
    alone (mu G), Phi is reset and not trained, the event is counted in the info, one
    RuntimeWarning is raised by ``sample``, and the chain accepts as it would without
    curiosity (fails if a blown-up L still rejected every proposal)."""
    m = models.get("gridworld")
    alg = m.algorithm("cameo-paper", num_episodes=4, mu=1.0, curiosity_weight=1.0, curiosity=dict(max_error=1e-9))
    with pytest.warns(RuntimeWarning, match="reset 60 times") as record:
        res = cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=30, progress=False)
    assert len([w for w in record if "curiosity network" in str(w.message)]) == 1
    info = res.infos
    assert np.asarray(info.curiosity_reset).all() and not np.asarray(info.curiosity_trained).any()
    assert np.asarray(info.is_accepted).mean() > 0.05
    np.testing.assert_array_equal(np.asarray(info.current_aux.curiosity_error), 0.0)
    assert int(np.asarray(res.final_state.curiosity.num_updates).max()) == 0


@pytest.mark.parametrize("name", [n if n in ("cartpole", "gridworld") else pytest.param(n, marks=pytest.mark.slow)
                                  for n in models.NAMES])  # one control task and one grid by default
def test_all_models_sample_under_cameo(name):
    m = models.get(name)
    res = run(cm.cameo(m, num_episodes=3), chains=2, steps=4)
    assert res.positions.shape == (2, 4, m.policy.num_params)
    assert np.isfinite(np.asarray(res.infos.current_log_estimate)).all()


def test_state_action_inputs_and_accepted_training():
    """inputs="state_action": Phi's prediction, hence L, depends on the actions (the same
    states with other actions give other errors; a Phi that ignored the one-hot action,
    which the old shape-only check allowed, fails), and train_on="accepted" trains on the
    kept point's episodes."""
    m = models.get("gridworld")
    res = run(cm.cameo(m, num_episodes=3, curiosity=dict(inputs="state_action", train_on="accepted")),
              chains=2, steps=5)
    assert res.final_state.curiosity.params["W1"].shape == (2, m.env.obs_size + 4, 150)
    cfg = cur.Curiosity(inputs="state_action")
    phi = cur.init(cfg, jax.random.key(0), m.env.obs_size, 4)
    traj = cm.rollout(m.env, m.policy, m.policy.init(jax.random.key(1)), jax.random.key(2), 4)
    other = traj._replace(actions=(traj.actions + 1) % 4)
    assert not np.allclose(np.asarray(cur.errors(cfg, phi, traj, 4)), np.asarray(cur.errors(cfg, phi, other, 4)))
    assert np.asarray(res.infos.curiosity_trained).all()


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(mu=1.5), "mu"), (dict(mu=-0.1), "mu"), (dict(temperature=0.0), "temperature"),
        (dict(curiosity=dict(learning_rate=0.0)), "learning_rate"),
        (dict(curiosity=dict(learning_rate=-1.0)), "learning_rate"),
        (dict(evaluation="magic"), "evaluation"), (dict(curiosity=dict(inputs="pixels")), "inputs"),
        (dict(curiosity=dict(train_on="all")), "train_on"), (dict(freeze_after=-1), "freeze_after"),
        (dict(evaluation="bootstrap", refresh_current=False), "refresh_current"),
        (dict(ess_threshold=0.0), "ess_threshold"), (dict(curiosity=dict(colour=1)), "curiosity"),
    ],
)
def test_bad_input(kw, match):
    with pytest.raises(ValueError, match=match):
        models.get("cliff").algorithm("cameo-paper", **kw)
