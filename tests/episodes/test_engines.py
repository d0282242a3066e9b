"""The episode engines behind one option (episodes.engines): ``auto``'s rule, the same chains from
every engine, and one-line errors."""

import jax
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import envs, models
from cameo_mcmc.episodes import engines
from cameo_mcmc.episodes.pool import auto_slots, pool_rollout_batch
from cameo_mcmc.episodes.rollout import rollout


@pytest.mark.parametrize("name, engine", [("cartpole", "pool"), ("acrobot", "pool"), ("cliff", "lockstep"),
                                          ("gridworld", "lockstep"), ("pendulum", "lockstep"),
                                          ("mountaincar-continuous", "lockstep")])
def test_auto_takes_the_pool_only_where_it_pays(name, engine):
    """Bugs: ``auto`` taking the pool on the grids (a table-lookup step: 0.50x lock-step,
    docs/benchmarks.md) or where every episode lasts the horizon, or lock-step on cartpole and
    acrobot (where the pool is 1.5-2.9x); the resolved engine is what the run records."""
    model = models.get(name)
    assert engines.resolve("auto", model.env) == engine
    assert cm.mcwm(model, refresh_current=False).hyperparameters["engine"] == engine


def test_kernels_that_read_trajectories_stay_in_lock_step():
    """Bug: ``auto`` giving the pool (no observations kept) to a kernel whose curiosity or
    gradient reads the trajectories, or a given pool accepted there and failing inside a trace."""
    model = models.get("cartpole")
    assert cm.cameo(model).hyperparameters["engine"] == "lockstep"
    assert cm.langevin(model).hyperparameters["engine"] == "lockstep"
    with pytest.raises(ValueError, match="keeps no trajectories and cameo-paper"):
        cm.cameo(model, engine="pool")


@pytest.mark.parametrize("bad", ["Pool", "pool:0", "pool:x", "async", 3])
def test_a_wrong_engine_is_one_line(bad):
    with pytest.raises(ValueError, match=r"engine must be one of auto, lockstep, pool") as err:
        cm.mcwm(models.get("cartpole"), refresh_current=False, engine=bad)
    assert "\n" not in str(err.value)


def test_every_engine_gives_the_lock_step_chain():
    """The engine changes the cost only: the exact PM chains on cartpole, uncorrelated and
    correlated (given action and reset uniforms), take the same decisions from the same estimates
    on lock-step, ``auto`` (a pool of ``auto_slots``) and a fixed pool. Bug: a pool that draws a
    job's streams from its slot, or pairs one chain's episodes with another chain's estimate.
    (Acrobot's equality rests on the compiler's choices: tests/episodes/test_pool.py.)"""
    model = models.get("cartpole")
    for corr in ({}, dict(correlation=0.9, common_resets=True)):
        runs = [cm.sample(cm.mcwm(model, refresh_current=False, num_episodes=5, engine=e, **corr), jax.random.key(4),
                          num_chains=16, num_steps=6, progress=False) for e in ("lockstep", "auto", "pool:8")]
        assert runs[1].metadata["hyperparameters"]["engine"] == "pool"
        for r in runs[1:]:
            np.testing.assert_array_equal(np.asarray(r.infos.is_accepted), np.asarray(runs[0].infos.is_accepted))
            np.testing.assert_array_equal(np.asarray(r.final_state.log_estimate),
                                          np.asarray(runs[0].final_state.log_estimate))
            np.testing.assert_allclose(np.asarray(r.positions), np.asarray(runs[0].positions), rtol=1e-5, atol=1e-6)


def test_a_batch_too_small_for_the_pool_runs_in_lock_step():
    """Under 64 jobs ``auto_slots`` is 0 and the pool runs rollout's program (4 chains x 5
    acrobot episodes were 0.66x lock-step on a pool): its results and a lock-step count of work.
    Bug: a fallback that drops the given streams or miscounts the episodes' steps."""
    assert [auto_slots(j) for j in (20, 63, 64, 320, 2560)] == [0, 0, 8, 32, 64]
    env = envs.make("cartpole")
    model = models.get("cartpole")
    thetas = 0.5 * jax.random.normal(jax.random.key(0), (4, model.policy.num_params))
    keys = jax.random.split(jax.random.key(1), 4)
    out, stats = pool_rollout_batch(env, model.policy, thetas, keys, 5)
    ref = jax.vmap(lambda th, k: rollout(env, model.policy, th, k, 5))(thetas, keys)
    np.testing.assert_array_equal(np.asarray(out.rewards), np.asarray(ref.rewards))
    np.testing.assert_array_equal(np.asarray(out.lengths), np.asarray(ref.lengths))
    assert int(stats.valid_steps) == int(np.sum(np.asarray(ref.lengths)))
    assert int(stats.iterations) == int(np.max(np.asarray(ref.lengths)))


def test_sample_s_engine_option_reruns_the_kernel_on_that_engine():
    """``sample(..., engine=)``, ``sample_budget`` and ``sample_smc`` take the engine too: the
    kernel rebuilt by its spec with every other hyperparameter kept, so the chains are those of the
    kernel built with that engine, and the run records it. Bugs: the option ignored (the run's
    metadata still says lockstep), or the rebuild dropping a given hyperparameter (N = 5 back to the
    model's default); on a kernel built without a model, or one without the option, one line."""
    model = models.get("cartpole")
    algo = cm.mcwm(model, refresh_current=False, num_episodes=5, engine="lockstep")
    run = lambda a, **kw: cm.sample(a, jax.random.key(4), num_chains=16, num_steps=4, progress=False, **kw)  # noqa: E731
    built = run(cm.mcwm(model, refresh_current=False, num_episodes=5, engine="pool:8"))
    given = run(algo, engine="pool:8")
    assert given.metadata["hyperparameters"]["engine"] == "pool:8"
    assert given.metadata["hyperparameters"]["num_episodes"] == 5
    np.testing.assert_array_equal(np.asarray(given.positions), np.asarray(built.positions))
    assert run(algo, engine="lockstep").metadata["hyperparameters"]["engine"] == "lockstep"
    budget = cm.sample_budget(algo, jax.random.key(4), num_chains=16, budget=20_000, engine="pool:8")
    assert budget.metadata["hyperparameters"]["engine"] == "pool:8"
    smc = cm.sample_smc(cm.smc(model, num_particles=8, num_episodes=2, max_levels=2, final_moves=0),
                        jax.random.key(0), num_populations=1, progress=False, engine="lockstep")
    assert smc.metadata["hyperparameters"]["engine"] == "lockstep"
    with pytest.raises(ValueError, match="keeps no trajectories"):
        run(models.get("cliff").algorithm("cameo-novelty"), engine="pool")
    plain = cm.pseudo_marginal(lambda k, th: -0.5 * (th ** 2).sum(), sigma=0.5)
    with pytest.raises(ValueError, match="built on a model") as err:
        cm.sample(plain, jax.random.key(0), num_chains=2, num_steps=2, initial_positions=np.zeros((2, 1)),
                  progress=False, engine="pool")
    assert "\n" not in str(err.value)
