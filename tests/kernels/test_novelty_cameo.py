"""CAMEO with a shared novelty estimator: the annealed chain's retained draws on a known target,
the shared update, the reduction to the exact pseudo-marginal chain, the schedule."""

from dataclasses import dataclass

import arviz as az
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.envs.base import Environment
from cameo_mcmc.episodes import novelty as nv
from cameo_mcmc.kernels.schedule import CuriositySchedule

Z = 3.5


@dataclass(frozen=True)
class Bandit(Environment):
    """One step, two actions: reward ``rewards[a]``; the final observation is the action taken."""

    rewards: tuple = (0.0, 1.0)
    name = "bandit"
    obs_size: int = 1
    num_actions: int = 2
    max_steps: int = 1

    def reset(self, key):
        return jnp.zeros(1), jnp.int32(0)

    def observe(self, state):
        return jnp.asarray(state, jnp.float32)[None]

    def step(self, key, state, action):
        a = jnp.asarray(action, jnp.int32)
        reward = jnp.asarray(self.rewards, jnp.float32)[a]
        return self.observe(a), a, reward, jnp.bool_(True), jnp.bool_(False)


def bandit_model(**defaults):
    env = Bandit()
    policy = cm.MLPPolicy(1, 2, hidden=(2,), init_scale=1.0)
    d = dict(sigma=0.6, temperature=1.0, num_episodes=4, gamma=1.0, num_steps=4000, **defaults)
    return models.Model(name="bandit", env=env, policy=policy, prior="normal:1", defaults=d)


def action_one_probability(policy, thetas):
    obs = jnp.zeros((1,))
    return np.asarray(jax.vmap(lambda th: jax.nn.softmax(policy.logits(th, obs))[..., 1])(thetas))


def reference_moment(model, draws=400_000):
    """E_f[pi_1] under f(theta) ∝ N(theta; 0, I) (pi_0 + pi_1 e): self-normalised importance
    sampling from the prior (weights in [1, e]: nearly exact), with its standard error."""
    thetas = jax.random.normal(jax.random.key(99), (draws, model.policy.num_params))
    p1 = action_one_probability(model.policy, thetas).astype(np.float64)
    w = (1 - p1) + p1 * np.e
    mean = np.sum(w * p1) / np.sum(w)
    se = np.sqrt(np.sum(w**2 * (p1 - mean) ** 2)) / np.sum(w)
    return mean, se


def counts_on_actions(model):
    return nv.Counts(1, 2, key_fn=lambda obs: obs[..., 0].astype(jnp.int32))


def retained_z(model, schedule_kw, retained_from, seed=0):
    alg = cm.cameo(model, curiosity=counts_on_actions(model), curiosity_weight=200.0, **schedule_kw)
    r = cm.sample(alg, jax.random.key(seed), num_chains=4, num_steps=4000, progress=False)
    p1 = action_one_probability(model.policy, r.positions[:, retained_from:].reshape(-1, model.policy.num_params))
    p1 = p1.reshape(4, -1)
    truth, se = reference_moment(model)
    mcse = float(az.mcse(p1, method="mean"))
    return abs(p1.mean() - truth) / np.sqrt(mcse**2 + se**2), r


def test_annealed_chain_retains_draws_of_the_task_target_and_a_weight_left_on_fails():
    """After the exploration phase (weight 200 on a count bonus over the two actions) the chain
    is the exact pseudo-marginal chain of p(theta) E[exp(G / T)]: the retained draws' mean of
    pi_1 matches the importance-sampling reference (MCSE z-test). The planted bug, the weight
    never reaching 0, tilts the retained draws toward policies that try both actions: the
    same test fails."""
    model = bandit_model()
    z, r = retained_z(model, dict(explore_steps=1000), 1000)
    assert np.all(np.asarray(r.infos.curiosity_weight)[:, 1000:] == 0)
    assert z < Z, z
    z_bug, _ = retained_z(model, dict(explore_steps=None), 1000)
    assert z_bug > 5, z_bug


def test_zero_weight_is_the_exact_pseudo_marginal_chain_step_for_step():
    """With w = 0 the kernel is the model's exact PM kernel under the same keys (same episodes,
    same decisions): fails if the novelty kernel drew its episodes or accept keys differently,
    or if it refreshed the current point."""
    m = models.get("cliff")
    a = cm.sample(cm.cameo(m, curiosity="counts", curiosity_weight=0.0, explore_steps=0, num_episodes=4),
                  jax.random.key(3), num_chains=4, num_steps=30, progress=False)
    b = cm.sample(m.algorithm("pm", num_episodes=4), jax.random.key(3), num_chains=4, num_steps=30,
                  progress=False)
    np.testing.assert_array_equal(a.infos.is_accepted, b.infos.is_accepted)
    np.testing.assert_allclose(a.positions, b.positions, rtol=1e-6)
    np.testing.assert_allclose(a.infos.proposal_log_estimate, b.infos.proposal_log_estimate, rtol=1e-6)


def test_the_shared_estimator_learns_from_every_chains_current_episodes():
    """One step: every chain holds the same counts afterwards, equal to the start's plus each
    chain's current (post-acceptance) episodes' cells; per chain, each holds its own. Guards an
    update from one chain only, from the proposals, or copies that drift apart; and the stored
    summary is the visited cells of the chain's current episodes."""
    m = models.get("cliff")
    for shared in (True, False):
        alg = cm.cameo(m, curiosity="counts", curiosity_weight=5.0, explore_steps=10, shared=shared,
                       num_episodes=3)
        est = nv.make("counts", m.env)
        positions = jax.vmap(m.policy.init)(jax.random.split(jax.random.key(0), 4))
        states = jax.vmap(alg.init)(positions, jax.random.split(jax.random.key(1), 4))
        new, info = alg.step(jax.random.split(jax.random.key(2), 4), states)
        visits = np.asarray(new.summary)
        kept = np.where(np.asarray(info.is_accepted)[:, None], visits, np.asarray(states.summary))
        np.testing.assert_array_equal(visits, kept)
        start = jax.tree.map(lambda x: x[0], states)
        again = jax.vmap(lambda th, k: est.visited(None, cm.rollout(m.env, m.policy, th, k, 3)))(
            positions, jax.random.split(jax.random.key(1), 4))
        np.testing.assert_array_equal(np.asarray(states.summary), np.asarray(again))  # the init's episodes
        assert start.step == 0
        counts = np.asarray(new.novelty.counts)
        if shared:
            np.testing.assert_array_equal(counts, np.broadcast_to(visits.sum(0), counts.shape))
        else:
            np.testing.assert_array_equal(counts, visits)
        assert np.asarray(info.curiosity_weight).tolist() == [5.0] * 4


def test_after_the_exploration_phase_the_estimator_is_frozen_and_scores_nothing():
    m = models.get("cliff")
    alg = cm.cameo(m, curiosity="counts", curiosity_weight=5.0, explore_steps=6, num_episodes=3)
    r = cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=12, progress=False)
    w = np.asarray(r.infos.curiosity_weight)
    assert (w[:, :6] == 5).all() and (w[:, 6:] == 0).all()
    assert np.asarray(r.infos.current_aux.curiosity_error)[:, 6:].max() == 0
    assert (np.asarray(r.infos.current_aux.curiosity_error)[:, :6] > 0).all()
    assert np.asarray(r.final_state.novelty.counts).sum(-1).tolist() == [
        float(np.asarray(r.final_state.novelty.counts)[0].sum())] * 2
    # once w = 0 the current point keeps the estimate it was accepted with (exact PM: no refresh,
    # no bonus): step k's current estimate is step k-1's kept one
    i = r.infos
    kept = np.where(np.asarray(i.is_accepted), np.asarray(i.proposal_log_estimate), np.asarray(i.current_log_estimate))
    np.testing.assert_array_equal(np.asarray(i.current_log_estimate)[:, 7:], kept[:, 6:-1])
    np.testing.assert_array_equal(np.asarray(r.final_state.log_estimate), kept[:, -1])


def test_ending_the_exploration_by_the_clock_gives_the_two_phase_draws():
    """``end_exploration`` lets one compiled step run both phases (a budget run's exploration is
    measured in env steps, so its length is not known when the step is built): the draws equal
    an always-on chain followed by an ``explore_steps=0`` chain from its state. Fails if the
    clock is not moved (the weight stays on) or the skipped summaries leak into the bonus."""
    from cameo_mcmc.kernels.novelty_cameo import end_exploration
    from cameo_mcmc.sampling.driver import initial_states

    m = models.get("cliff")
    kw = dict(curiosity="counts", curiosity_weight=5.0, num_episodes=3)
    one = cm.cameo(m, **kw, explore_steps=1000)
    # started from its initial states (a continued run): sample keeps the 1000-step schedule of a
    # run that explores in all its 6 steps, as a budget run's first phase does
    start = initial_states(one, jax.random.key(1), num_chains=2)
    a = cm.sample(one, jax.random.key(1), num_chains=2, num_steps=6, progress=False, initial_state=start)
    b = cm.sample(one, jax.random.key(2), num_chains=2, num_steps=6, progress=False,
                  initial_state=end_exploration(a.final_state, 1000))
    on, off = cm.cameo(m, **kw, explore_steps=None), cm.cameo(m, **kw, explore_steps=0)
    ra = cm.sample(on, jax.random.key(1), num_chains=2, num_steps=6, progress=False)
    rb = cm.sample(off, jax.random.key(2), num_chains=2, num_steps=6, progress=False, initial_state=ra.final_state)
    np.testing.assert_array_equal(np.asarray(a.positions), np.asarray(ra.positions))
    np.testing.assert_array_equal(np.asarray(b.positions), np.asarray(rb.positions))
    assert (np.asarray(b.infos.curiosity_weight) == 0).all()
    np.testing.assert_array_equal(np.asarray(b.final_state.novelty.counts), np.asarray(a.final_state.novelty.counts))


def test_a_budget_run_compiles_one_step_program_for_both_phases():
    """``cameo-mcmc compare``/``run``'s budget path (``sample_at_budget``) continues the exploration
    phase's chains with the same compiled step (a second program was a second compilation:
    seconds on the CPU); the retained draws have w = 0."""
    from cameo_mcmc.cli.common import sample_at_budget
    from cameo_mcmc.sampling import driver

    m = models.get("gridworld")
    alg = m.algorithm("cameo", num_episodes=3)
    before = set(driver._COMPILED)
    idata = sample_at_budget(alg, m, 2, 0, 20_000, False)
    assert len(set(driver._COMPILED) - before) == 1
    assert idata.warmup_posterior.sizes["draw"] > 0
    assert float(idata.sample_stats["curiosity_weight"].max()) == 0


def test_exploration_is_warmup_in_the_inference_data(tmp_path):
    """The exploration phase lands in ArviZ's warmup groups (numbered 0..E-1), the retained
    draws in the posterior (E..K-1); its env steps are the adaptation's; a NetCDF round trip
    keeps both."""
    from cameo_mcmc import diagnostics

    m = models.get("gridworld")
    alg = cm.cameo(m, curiosity="counts", curiosity_weight=5.0, explore_steps=8, num_episodes=3)
    r = cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=20, progress=False)
    idata = diagnostics.to_inference_data(r, m, seed=0)
    assert idata.posterior.sizes["draw"] == 12 and idata.warmup_posterior.sizes["draw"] == 8
    assert idata.posterior.draw.values[0] == 8
    steps = np.asarray(r.infos.env_steps)
    assert int(idata.posterior.attrs["adaptation_env_steps"]) == int(steps[:, :8].sum())
    assert int(idata.sample_stats["env_steps"].values.sum()) == int(steps[:, 8:].sum())
    assert "exploration phase" in diagnostics.moving_target_note(idata) or "explored" in \
        diagnostics.moving_target_note(idata)
    back = diagnostics.load(diagnostics.save(idata, tmp_path / "s.nc"))
    assert "warmup_posterior" in back.groups() and back.posterior.sizes["draw"] == 12


def test_schedule_steps_and_ramps_to_zero():
    s = CuriositySchedule(4.0, explore_steps=10)
    assert np.asarray(s(jnp.arange(12))).tolist() == [4.0] * 10 + [0.0] * 2
    ramp = CuriositySchedule(4.0, explore_steps=10, anneal_steps=4)
    np.testing.assert_allclose(np.asarray(ramp(jnp.arange(12))), [4] * 6 + [4, 3, 2, 1] + [0, 0])
    always = CuriositySchedule(4.0)
    assert not always.anneals and float(always(jnp.int32(10**6))) == 4.0


@pytest.mark.parametrize("kw,match", [
    (dict(curiosity_weight=-1.0), "curiosity_weight must be"),
    (dict(explore_steps=-3), "explore_steps must be"),
    (dict(explore_steps=10, anneal_steps=20), "anneal_steps must be"),
    (dict(shared="yes"), "shared must be"),
    (dict(curiosity="hash"), "curiosity must be one of"),
    (dict(novelty_seed=-1), "novelty_seed"),
    (dict(mu=0.5), "unknown hyperparameter"),
])
def test_bad_settings_are_one_line_errors(kw, match):
    with pytest.raises(ValueError, match=match) as e:
        cm.cameo(models.get("cliff"), **{"curiosity": "counts", **kw})
    assert "\n" not in str(e.value)


def test_checkpoint_resume_is_bitwise_across_the_exploration_phase(tmp_path, monkeypatch):
    """A run checkpointed mid-exploration and resumed equals the uninterrupted run bitwise (the
    shared counts, the estimator's key and the stored summaries are all in the checkpoint).
    Fails on a kernel state a checkpoint cannot hold (a typed key) or one it drops."""
    m = models.get("cliff")
    alg = cm.cameo(m, curiosity="counts", curiosity_weight=5.0, explore_steps=4, num_episodes=2)
    kw = dict(num_chains=2, num_steps=8, progress=False)
    whole = cm.sample(alg, jax.random.key(4), **kw)
    from cameo_mcmc.sampling import checkpoint as run_checkpoint

    real = run_checkpoint.write_run

    def die_after_first(*args, **kwargs):  # the process dies after its first checkpoint (step 3)
        real(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(run_checkpoint, "write_run", die_after_first)
    with pytest.raises(KeyboardInterrupt):
        cm.sample(alg, jax.random.key(4), checkpoint=str(tmp_path), checkpoint_every=3, **kw)
    monkeypatch.setattr(run_checkpoint, "write_run", real)
    resumed = cm.sample(alg, jax.random.key(4), checkpoint=str(tmp_path), checkpoint_every=3, **kw)
    for a, b in zip(jax.tree.leaves((whole.positions, whole.infos, whole.final_state)),
                    jax.tree.leaves((resumed.positions, resumed.infos, resumed.final_state))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
