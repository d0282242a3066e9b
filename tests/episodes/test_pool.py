"""The slot pool (episodes.pool): the lock-step rollout's episodes, whatever slot ran them."""

import importlib.util

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import envs, models
from cameo_mcmc.episodes import pool
from cameo_mcmc.episodes.pool import pool_rollout, pool_rollout_batch
from cameo_mcmc.episodes.rollout import rollout

TASKS = ["cartpole", "acrobot", "cliff", "gridworld"]
if importlib.util.find_spec("gymnax"):
    TASKS.append("gymnax:MountainCar-v0")


def _batch(name, B=5, E=4, scale=0.5, seed=0):
    model = models.get(name)
    thetas = scale * jax.random.normal(jax.random.key(seed), (B, model.policy.num_params))
    keys = jax.random.split(jax.random.key(seed + 1), B)
    return model, thetas, keys, E


def _lockstep(model, thetas, keys, E):
    return jax.jit(jax.vmap(lambda th, k: rollout(model.env, model.policy, th, k, E)))(thetas, keys)


def _assert_same(traj, out):
    for field in ("rewards", "lengths", "terminated", "truncated"):
        np.testing.assert_array_equal(np.asarray(getattr(out, field)), np.asarray(getattr(traj, field)), err_msg=field)
    np.testing.assert_array_equal(np.asarray(out.returns(0.97)), np.asarray(traj.returns(0.97)))


# Acrobot's equality rests on the compiler's choices (the suite's fast-compile flags change its last
# bits; tests/conftest.py): it is checked under XLA's defaults, what users get.
@pytest.mark.parametrize("name", [pytest.param(t, marks=pytest.mark.default_compiler) if t == "acrobot" else t
                                  for t in TASKS])
@pytest.mark.parametrize("slots", [3, 64])
def test_pool_equals_lockstep_rollout_bit_for_bit(name, slots):
    """Bugs: a slot that starts its next job from another job's reset, draws the uniforms of
    another (episode, step), writes its reward to another job's row or time, or records the
    length off by one; any of them changes some episode's rewards or lengths. (One slot on
    acrobot differs in the last bit: XLA compiles its RK4 for a batch of one differently, and
    the chaotic swing amplifies it; docs/benchmarks.md.)"""
    model, thetas, keys, E = _batch(name)
    out, stats = pool_rollout_batch(model.env, model.policy, thetas, keys, E, num_slots=slots)
    traj = _lockstep(model, thetas, keys, E)
    _assert_same(traj, out)
    assert int(stats.valid_steps) == int(traj.lengths.sum())
    assert int(stats.slot_steps) >= int(stats.valid_steps)


@pytest.mark.parametrize("name", ["cartpole", "cliff", "gridworld"])
def test_one_slot_runs_the_jobs_one_after_another(name):
    """One slot: every step computed is some episode's step (utilization 1), and the episodes
    are still the rollout's (a refill that skips or repeats a job would show)."""
    model, thetas, keys, E = _batch(name, B=3, E=3)
    out, stats = pool_rollout_batch(model.env, model.policy, thetas, keys, E, num_slots=1)
    _assert_same(_lockstep(model, thetas, keys, E), out)
    assert float(stats.utilization) == 1.0


def test_planted_bug_a_slot_that_keeps_its_old_job_fails():
    """The equality test catches a pool whose slot goes on from its finished episode's state
    instead of the next job's reset (the bug the pool is most likely to have)."""
    model, thetas, keys, E = _batch("cartpole")

    def stale(ended, next_job, num_jobs, job, t, state0, obs0, nstate, nobs):
        rank = jnp.cumsum(ended) - 1
        takes = ended & (next_job + rank < num_jobs)
        job = jnp.where(ended, jnp.where(takes, next_job + rank, num_jobs), job)
        return job, jnp.where(takes, 0, t + 1), nstate, nobs, next_job + jnp.sum(takes).astype(jnp.int32)

    run = lambda: jax.jit(lambda th, k: pool._pool(model.env, model.policy, th, k, E, 4))(thetas, keys)[0]  # noqa: E731
    traj = _lockstep(model, thetas, keys, E)
    _assert_same(traj, run())
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pool, "_refill", stale)
        with pytest.raises(AssertionError):
            _assert_same(traj, run())


def test_vmapped_pool_shares_one_pool_and_equals_the_batch():
    """``vmap(pool_rollout)`` (how an estimator calls it per chain) must give each chain its
    own episodes: a rule that mixed up the chains' rows or keys would not equal the batch."""
    model, thetas, keys, E = _batch("cartpole", B=6)
    vm = jax.jit(jax.vmap(lambda th, k: pool_rollout(model.env, model.policy, th, k, E, num_slots=8)))(thetas, keys)
    out, _ = pool_rollout_batch(model.env, model.policy, thetas, keys, E, num_slots=8)
    _assert_same(out, vm)
    nested = jax.jit(jax.vmap(jax.vmap(lambda th, k: pool_rollout(model.env, model.policy, th, k, E, num_slots=8))))(
        thetas.reshape(2, 3, -1), keys.reshape(2, 3))
    np.testing.assert_array_equal(np.asarray(nested.rewards).reshape(out.rewards.shape), np.asarray(out.rewards))


def test_given_uniforms_and_resets_equal_the_rollouts():
    """The correlated kernel's common random numbers: the pool must read each job's own rows
    of the given action and reset uniforms (not its slot's, not another episode's)."""
    env = envs.make("cartpole")
    model = models.get("cartpole")
    E = 4
    th = 0.7 * jax.random.normal(jax.random.key(3), (model.policy.num_params,))
    u = jax.random.uniform(jax.random.key(4), (E, env.max_steps))
    r = jax.random.uniform(jax.random.key(5), (E, env.reset_uniforms))
    traj = rollout(env, model.policy, th, jax.random.key(6), E, action_uniforms=u, reset_uniforms=r)
    out = pool_rollout(env, model.policy, th, jax.random.key(6), E, num_slots=3, action_uniforms=u, reset_uniforms=r)
    _assert_same(traj, out)


def test_pseudo_marginal_chains_equal_with_the_pool():
    """The exact PM chain on the pool takes the same MH decisions from the same episodes: its
    draws equal the lock-step engine's (a pool that reordered chains' estimates would not)."""
    model = models.get("cliff")
    runs = [cm.sample(cm.mcwm(model, refresh_current=False, engine=e), jax.random.key(2), num_chains=3,
                      num_steps=40, progress=False) for e in ("lockstep", "pool:6")]
    np.testing.assert_array_equal(np.asarray(runs[0].positions), np.asarray(runs[1].positions))
    np.testing.assert_array_equal(np.asarray(runs[0].infos.env_steps), np.asarray(runs[1].infos.env_steps))


@pytest.mark.parametrize("bad", [0, -2, 2.5, True, "8"])
def test_bad_num_slots_is_one_line(bad):
    model = models.get("cartpole")
    with pytest.raises(ValueError, match="num_slots must be an integer >= 1"):
        pool_rollout(model.env, model.policy, jnp.zeros(model.policy.num_params), jax.random.key(0), 2, num_slots=bad)
