"""Tempered SMC for noisy targets (kernels.smc, kernels.smc_model, sampling.smc_driver).

The known target: x ~ N(0, s0^2 I), a Gaussian likelihood N(y; x, I) estimated without bias by
the mean of n log-normal pieces exp(log L(x) + sigma z_i - sigma^2 / 2), z_i the pieces' normals
(the auxiliary variables). The final particles' moments and the log-evidence of independent
populations are z-tested against the exact posterior and evidence.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.kernels import smc
from cameo_mcmc.kernels.smc_estimator import stratified_uniforms
from cameo_mcmc.kernels.smc_model import next_num_episodes

Y = jnp.array([1.0, -0.5])
S0, SIGMA = 2.0, 1.0
POST_MEAN = np.asarray(Y) * S0 ** 2 / (S0 ** 2 + 1)
POST_VAR = S0 ** 2 / (S0 ** 2 + 1)
LOG_Z = float(np.sum(-0.5 * np.asarray(Y) ** 2 / (S0 ** 2 + 1) - 0.5 * np.log(2 * np.pi * (S0 ** 2 + 1))))


def _log_lik(x):
    return jnp.sum(-0.5 * (Y - x) ** 2 - 0.5 * jnp.log(2 * jnp.pi))


def _values(key, x, noise):
    return _log_lik(x) + SIGMA * noise[:, 0] - SIGMA ** 2 / 2, {}


ESTIMATOR = smc.NoisyEstimator(_values, lambda v: jax.nn.logsumexp(v) - jnp.log(v.shape[0]), 1)


def _gaussian(scale):
    return lambda x: jnp.sum(-0.5 * x ** 2 / scale ** 2 - 0.5 * jnp.log(2 * jnp.pi * scale ** 2))


def _values_with_position(key, x, noise):
    v, _ = _values(key, x, noise)
    return v, {"x": jnp.broadcast_to(x, (noise.shape[0],) + x.shape)}


# a novelty for the early levels: a bonus for distance from the estimator's running centre
EXPLORATION = smc.Exploration(
    init=lambda key: jnp.zeros(2),
    bonus=lambda c, extras: jnp.sum((extras["x"][0] - c) ** 2),
    update=lambda c, key, extras: 0.5 * c + 0.5 * jnp.mean(extras["x"][:, 0], axis=0),
    weight=lambda lam: 1.0 * jnp.maximum(0.0, 1.0 - lam / 0.8))


def _populations(num=40, particles=600, q0_scale=S0, grow=False, moves=15, waste_free=None, split=False,
                 exploration=None):
    """Final particles' means, variances and log-evidence of ``num`` independent populations."""
    log_prior, log_q0 = _gaussian(S0), _gaussian(q0_scale)
    est = ESTIMATOR if exploration is None else ESTIMATOR._replace(values=_values_with_position)
    kernel = jax.jit(smc.build_kernel(est, log_prior, log_q0, target_ess=0.5, num_moves=moves, correlation=0.5,
                                        waste_free=waste_free, split=split, exploration=exploration))
    init = jax.jit(lambda x, k: smc.init(x, k, est, log_prior, log_q0, 2, 1.0, exploration)[0])
    extend = jax.jit(lambda k, s: smc.extend(k, s, 2, ESTIMATOR)[0])

    @jax.jit
    def run(key):
        x0 = q0_scale * jax.random.normal(jax.random.fold_in(key, 0), (particles, 2))
        state = init(x0, jax.random.fold_in(key, 1))
        if grow:  # to lambda <= 0.5 with 2 pieces, 2 more there, then to the target
            state, _ = jax.lax.scan(lambda s, k: (kernel(k, s, 0.5)[0], None), state,
                                    jax.random.split(jax.random.fold_in(key, 2), 6))
            state = extend(jax.random.fold_in(key, 3), state)
        state, _ = jax.lax.scan(lambda s, k: (kernel(k, s)[0], None), state,
                                jax.random.split(jax.random.fold_in(key, 4), 8))
        return state.position.mean(0), state.position.var(0), state.log_evidence, state.tempering

    means, variances, log_z, lam = jax.vmap(run)(jax.random.split(jax.random.key(7), num))
    assert np.all(np.asarray(lam) == 1.0)
    return np.asarray(means), np.asarray(variances), np.asarray(log_z)


def _z(samples, exact):
    samples = np.asarray(samples)
    return (samples.mean(0) - exact) / (samples.std(0, ddof=1) / np.sqrt(len(samples)))


def _assert_known_target(means, variances, log_z, bound=4.0):
    assert np.all(np.abs(_z(means, POST_MEAN)) < bound), _z(means, POST_MEAN)
    assert np.all(np.abs(_z(variances, POST_VAR)) < bound), _z(variances, POST_VAR)
    assert abs(_z(log_z, LOG_Z)) < bound, _z(log_z, LOG_Z)


def test_known_target_moments_and_evidence():
    """The final particles' mean and variance and the log-evidence of 40 populations match the
    exact posterior and evidence (MCSE z-tests): fails on wrong incremental weights, a move that
    does not keep the level's target, or a log-evidence that forgets a level."""
    _assert_known_target(*_populations())


def test_known_target_from_another_initial_distribution_with_growing_pieces():
    """From q0 = N(0, 1) under an N(0, 2^2) prior, with the pieces grown from 2 to 4 at
    lambda = 0.5: the bridge's prior term and the extension's weight are exact (fails if either
    is left out)."""
    _assert_known_target(*_populations(q0_scale=1.0, grow=True))


def test_waste_free_levels_keep_the_known_target():
    """Waste-free SMC (100 chains of 6 states a level, every state a particle): the moments and
    the evidence still match (fails if the chains' states were combined in the wrong order, or
    the weights were taken over the ancestors only)."""
    _assert_known_target(*_populations(waste_free=6, q0_scale=1.0))


def test_split_moves_keep_the_known_target():
    """theta with u fixed, then u with theta fixed, in every move: both MH tests leave the level
    invariant (fails if the u-move skipped its test, or the theta-move redrew u)."""
    _assert_known_target(*_populations(split=True, moves=8))


def test_a_novelty_in_the_early_levels_leaves_the_target_exact():
    """A bonus for moving away from the population's running centre, weighted on up to
    lambda = 0.8, one move a level: the levels after it target the known posterior, whose
    moments and evidence the final particles match (fails if the bonus's change between levels
    is left out of the weights: z = 6 on the mean when planted, or its weight never reaches 0)."""
    _assert_known_target(*_populations(exploration=EXPLORATION, moves=1))


def test_one_move_a_level_still_has_the_target_moments():
    """With one move a level the weights, not the moves, carry the particles to the posterior:
    the moments still match (the control of the planted test below)."""
    means, variances, _ = _populations(num=20, moves=1)
    assert np.all(np.abs(_z(means, POST_MEAN)) < 4) and np.all(np.abs(_z(variances, POST_VAR)) < 4)


def test_planted_resampling_without_weights_fails(monkeypatch):
    """Resampling that ignores the weights, one move a level: the particles stay near the prior
    and the moments fail (with many moves the moves alone would fix them; the evidence fails)."""
    select = smc._select
    monkeypatch.setattr(smc, "_select", lambda key, state, lw, r: select(key, state, jnp.zeros_like(lw), r))
    means, variances, _ = _populations(num=20, moves=1)
    assert np.any(np.abs(_z(means, POST_MEAN)) > 4) or np.any(np.abs(_z(variances, POST_VAR)) > 4)


def test_planted_weights_from_the_proposals_estimate_fail(monkeypatch):
    """Storing the last proposal's estimate whether or not it was accepted (the weights then read
    an estimate the particle does not hold): the test above fails."""
    from cameo_mcmc.kernels import smc_moves

    mh = smc_moves.metropolis_hastings

    def leaky(key, new_est, new_prior, est, prior, current, proposed, *a):
        kept, accepted, p, nonfinite = mh(key, new_est, new_prior, est, prior, current, proposed, *a)
        return {**kept, "log_estimate": proposed["log_estimate"]}, accepted, p, nonfinite

    monkeypatch.setattr(smc_moves, "metropolis_hastings", leaky)
    with pytest.raises(AssertionError):
        _assert_known_target(*_populations(num=20))


def test_stratified_resets_hold_one_episode_per_stratum():
    """Each block's column has one episode in each of its strata, and the values are in [0, 1):
    fails if the blocks or the columns share a permutation the wrong way."""
    u = np.asarray(stratified_uniforms(jax.random.key(0), 12, 3, 4))
    assert u.shape == (12, 3) and np.all((u >= 0) & (u < 1))
    for b in range(3):
        for j in range(3):
            assert sorted(np.floor(u[4 * b:4 * b + 4, j] * 4).astype(int)) == [0, 1, 2, 3]


def test_episodes_grow_by_doubling_to_the_target_count():
    """N doubles while lambda * sd(l) exceeds the target sd, never past N, and reaches N at
    lambda = 1."""
    sd = np.full(8, 10.0)
    assert next_num_episodes(5, 20, 0.05, sd, 1.0) == 5
    assert next_num_episodes(5, 20, 0.5, sd, 1.0) == 10
    assert next_num_episodes(10, 15, 0.5, sd, 1.0) == 15
    assert next_num_episodes(10, 40, 1.0, np.zeros(8), 1.0) == 20


# cartpole's runs here: the flat prior and fresh stratified starts, uncapped (not the tuned option's)
TINY = dict(prior="flat", resets="stratified", max_env_steps=None)


@pytest.fixture(scope="module")
def cartpole_runs():
    model = models.get("cartpole")
    algo = cm.smc(model, num_particles=8, num_episodes=2, initial_episodes=1, num_moves=2, final_moves=2,
                  temperature=20.0, **TINY)
    both = cm.sample_smc(algo, jax.random.key(3), num_populations=2, progress=False)
    one = cm.sample_smc(algo, jax.random.key(3), num_populations=1, progress=False)
    return model, both, one


def test_populations_are_independent_runs(cartpole_runs):
    """Population 0 is the same bit for bit whether another population runs beside it: fails if a
    population's path reads another's particles (R-hat across them would then be meaningless)."""
    _, both, one = cartpole_runs
    np.testing.assert_array_equal(np.asarray(both.positions[0]), np.asarray(one.positions[0]))
    assert both.reached_target.all() and int(both.env_steps[0]) == int(one.env_steps[0]) > 0


def test_resume_from_a_level_checkpoint_is_bitwise(cartpole_runs, tmp_path, monkeypatch):
    """A run stopped after its fifth saved level of the second population and resumed from the
    folder gives the uninterrupted run's particles bit for bit (fails if a checkpoint loses the
    step index, the episodes' count or a finished population)."""
    from cameo_mcmc.sampling import smc_driver

    model, both, _ = cartpole_runs
    algo = cm.smc(model, num_particles=8, num_episodes=2, initial_episodes=1, num_moves=2, final_moves=2,
                  temperature=20.0, **TINY)
    save, calls = smc_driver._save, []

    def crash(folder, identity, done, current):
        save(folder, identity, done, current)
        calls.append(1)
        if len(done) == 1 and current is not None and len(current.rows) == 5:
            raise KeyboardInterrupt

    monkeypatch.setattr(smc_driver, "_save", crash)
    with pytest.raises(KeyboardInterrupt):
        cm.sample_smc(algo, jax.random.key(3), num_populations=2, progress=False, checkpoint=str(tmp_path))
    monkeypatch.setattr(smc_driver, "_save", save)
    resumed = cm.sample_smc(algo, jax.random.key(3), num_populations=2, progress=False, checkpoint=str(tmp_path))
    np.testing.assert_array_equal(np.asarray(resumed.positions), np.asarray(both.positions))
    np.testing.assert_array_equal(resumed.env_steps, both.env_steps)
    with pytest.raises(ValueError, match="another run"):
        cm.sample_smc(algo, jax.random.key(4), num_populations=2, progress=False, checkpoint=str(tmp_path))


def test_a_callback_sees_every_step_and_changes_nothing(cartpole_runs):
    """The callback gets each step's row, state and running env steps, population by population,
    and the particles are the same bit for bit as without it (fails if the hook consumed a key,
    skipped the growth or final steps, or reported another population's env steps)."""
    model, both, _ = cartpole_runs
    algo = cm.smc(model, num_particles=8, num_episodes=2, initial_episodes=1, num_moves=2, final_moves=2,
                  temperature=20.0, **TINY)
    seen = []
    watched = cm.sample_smc(algo, jax.random.key(3), num_populations=2, progress=False,
                            callback=lambda p, state, row, steps: seen.append((p, row["kind"], steps,
                                                                               state.position.shape)))
    np.testing.assert_array_equal(np.asarray(watched.positions), np.asarray(both.positions))
    for p in (0, 1):
        rows = [r for r in seen if r[0] == p]
        assert len(rows) == int(np.sum(both.levels["kind"][p] >= 0)) and rows[-1][2] == int(both.env_steps[p])
        assert {r[1] for r in rows} == {0, 1, 2} and all(r[3] == (8, model.policy.num_params) for r in rows)
        assert all(a[2] < b[2] for a, b in zip(rows, rows[1:]))


def test_sample_refuses_an_smc_kernel_in_one_line():
    """``cm.sample`` given the SMC kernel (pendulum's default) says to use ``sample_smc``, not a
    traceback from inside the chains' scan."""
    with pytest.raises(ValueError, match="sample_smc"):
        cm.sample(models.get("pendulum").algorithm(), jax.random.key(0), num_chains=2, num_steps=2)


def test_inference_data_has_populations_as_chains(cartpole_runs):
    """ArviZ sees populations as chains and particles as draws; the levels are in their group and
    the env steps add up to the run's."""
    from cameo_mcmc import diagnostics

    model, both, _ = cartpole_runs
    idata = diagnostics.to_inference_data(both, model, seed=3)
    assert idata.posterior["theta"].shape[:2] == (2, 8)
    assert int(idata.sample_stats["env_steps"].values.sum()) == int(both.env_steps.sum())
    temps = idata.smc_levels["tempering"].values[0]
    assert np.nanmax(temps) == 1.0 and np.all(np.diff(temps[np.isfinite(temps)]) >= 0)
    assert idata.posterior.attrs["kernel"] == "smc"


@pytest.mark.parametrize("hyper", [dict(num_particles=0), dict(target_ess=1.5), dict(correlation=1.0),
                                   dict(num_episodes=10, initial_episodes=3)])
def test_bad_hyperparameters_are_one_line(hyper):
    """0 particles, an ESS share outside (0, 1), rho = 1, or episodes that cannot grow in whole
    stratified blocks: a ValueError naming the parameter before anything is traced."""
    with pytest.raises(ValueError, match=next(iter(hyper)) if "initial" not in str(hyper) else "multiple"):
        cm.smc(models.get("pendulum"), **hyper)


def test_the_readme_smc_block_runs_as_written():
    """The README's tempered SMC block, as written there (after the blocks that import jax, cm,
    models and diagnostics): fails if it drifted from the API."""
    import pathlib
    import re

    from cameo_mcmc import diagnostics

    readme = (pathlib.Path(__file__).parents[2] / "README.md").read_text()
    block = re.search(r"Tempered SMC \(`cm.smc`.*?```python\n(.*?)```", readme, re.S).group(1)
    ns = {"jax": jax, "cm": cm, "models": models, "diagnostics": diagnostics}
    exec(compile(block, "README.md", "exec"), ns)
    assert ns["run"].positions.shape[:2] == (2, 32) and "smc_levels" in ns["idata"].groups()


def test_counts_in_the_early_levels_record_the_particles_visits():
    """The cliff with counts: each episode's visited cells are kept with the particle, the shared
    counts grow from every particle's visits while the weight is on, and the run ends at the
    target with the weight 0 (fails if the visits were not recorded, the counts never updated, or
    the exploration's weight were left on at the end)."""
    model = models.get("cliff")
    algo = cm.smc(model, num_particles=8, num_episodes=2, num_moves=1, final_moves=1, curiosity="counts",
                  curiosity_weight=1.0, explore_levels=3)
    state, _ = jax.jit(algo.algorithm.init)(jax.random.key(0))
    assert state.extras["visited"].shape == (8, 2, model.env.num_cells) and bool(state.extras["visited"].any())
    step = jax.jit(algo.algorithm.step)
    new, _ = step(jax.random.key(1), state, 1.0)
    counts, weight = new.novelty
    assert float(counts.counts.sum()) > 0 and 0 < float(new.tempering) <= 0.5 / 3 + 1e-6
    for i in range(60):
        new, _ = step(jax.random.key(2 + i), new, 1.0)
        if float(new.tempering) >= 1.0:
            break
    assert float(new.tempering) == 1.0 and float(new.novelty[1]) == 0.0


def test_split_moves_store_stratified_resets_in_u():
    """With split moves the resets are part of u: each block of the stored reset uniforms holds
    one episode per stratum, and a u-move draws a new such design (fails if the stored resets
    were independent, or the u-move kept them)."""
    from jax.scipy.special import ndtr

    model = models.get("pendulum")
    algo = cm.smc(model, num_particles=4, num_episodes=8, initial_episodes=4, moves="split", resets="stratified")
    est = algo.algorithm.estimator
    z = est.draw(jax.random.key(0), 8)
    h = z.shape[1] - model.env.reset_uniforms
    u = np.asarray(ndtr(z[:, h:]))
    for block in (u[:4], u[4:]):
        for j in range(u.shape[1]):
            assert sorted(np.floor(block[:, j] * 4).astype(int)) == [0, 1, 2, 3]
    z2 = est.refresh(jax.random.key(1), z, 0.99)
    assert not np.allclose(np.asarray(z2[:, h:]), np.asarray(z[:, h:]))
    assert np.corrcoef(np.asarray(z2[:, :h]).ravel(), np.asarray(z[:, :h]).ravel())[0, 1] > 0.95


def test_common_stratified_resets_are_a_latin_hypercube_driven_by_u():
    """``resets="common-stratified"``: the starts are a function of u alone (the same u gives the
    same returns under any key; fails if the resets were drawn from the key), each block keeps
    one start per stratum (fails if the ranks were taken over all episodes instead of each
    block), and a Crank-Nicolson move of u with rho = 0.99 moves the starts a little (fails if
    the move redrew them)."""
    from cameo_mcmc.kernels.smc_model import latin_uniforms

    z = jax.random.normal(jax.random.key(0), (8, 6))
    u = np.asarray(latin_uniforms(z, 4))
    assert u.shape == (8, 3) and np.all((u >= 0) & (u < 1))
    for block in (u[:4], u[4:]):
        for j in range(3):
            assert sorted(np.floor(block[:, j] * 4).astype(int)) == [0, 1, 2, 3]
    model = models.get("pendulum")
    algo = cm.smc(model, num_particles=4, num_episodes=8, initial_episodes=4, resets="common-stratified")
    est = algo.algorithm.estimator
    noise = est.draw(jax.random.key(1), 8)
    theta = 0.3 * jax.random.normal(jax.random.key(2), (model.policy.num_params,))
    a, _ = est.values(jax.random.key(3), theta, noise)
    b, _ = est.values(jax.random.key(4), theta, noise)
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    h = noise.shape[1] - 2 * model.env.reset_uniforms
    moved = est.refresh(jax.random.key(5), noise, 0.99)
    before, after = np.asarray(latin_uniforms(noise[:, h:], 4)), np.asarray(latin_uniforms(moved[:, h:], 4))
    assert 0 < np.abs(after - before).mean() < 0.1


def test_a_budget_ends_the_populations_at_their_share():
    """The CLI's sampling at an env-step budget gives each population its share
    (``max_env_steps``): fails if SMC ignored the budget and ran to the target."""
    import json

    from cameo_mcmc.cli.common import sample_model

    idata = sample_model(models.get("cartpole"), "smc", {"num_particles": 8, "num_episodes": 2}, 2, None, 0,
                         False, budget=20_000)
    assert int(idata.sample_stats["env_steps"].values.sum()) <= 30_000
    assert not all(json.loads(idata.posterior.attrs["reached_target"]))


def test_a_cap_stops_the_final_moves_before_it_is_passed():
    """At the target a round of final moves starts only if the last round's env steps fit in
    ``max_env_steps``: fails if the cap were checked only after the round that passes it (the
    population overshooting by a round), or if the cap changed the steps it lets run."""
    model = models.get("cartpole")
    kw = dict(num_particles=8, num_episodes=2, initial_episodes=2, num_moves=5, final_moves=40, prior="normal:1",
              max_env_steps=None)
    free = cm.sample_smc(cm.smc(model, **kw), jax.random.key(3), num_populations=1, progress=False)
    kinds, steps = np.asarray(free.levels["kind"][0]), np.asarray(free.levels["env_steps"][0])
    finals = np.flatnonzero(kinds == 2)
    assert len(finals) == 8
    after_two = int(steps[: finals[1] + 1].sum())  # the env steps once two final rounds ran (init aside)
    cap = int(free.env_steps[0]) - int(steps[kinds >= 0].sum()) + after_two + int(steps[finals[2]]) // 2
    capped = cm.sample_smc(cm.smc(model, **{**kw, "max_env_steps": cap}), jax.random.key(3), num_populations=1,
                           progress=False)
    assert int(np.sum(np.asarray(capped.levels["kind"][0]) == 2)) == 2
    assert int(capped.env_steps[0]) <= cap
    np.testing.assert_array_equal(np.asarray(capped.positions), np.asarray(
        cm.sample_smc(cm.smc(model, **{**kw, "final_moves": 10}), jax.random.key(3), num_populations=1,
                      progress=False).positions))
