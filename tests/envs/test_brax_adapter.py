"""Brax environments through the adapter (the optional extra ``[brax]``): Brax's own step,
replayed on the episodes ``rollout`` runs, and a model sampled inside the compiled program."""

import jax
import numpy as np
import pytest

brax_envs = pytest.importorskip("brax.envs")

import cameo_mcmc as cm  # noqa: E402
from cameo_mcmc import models  # noqa: E402

NAME, BACKEND = "inverted_pendulum", "positional"


@pytest.fixture(scope="module")
def brax_model():
    return models.get(f"brax:{NAME}", backend=BACKEND, max_steps=60)


def test_rollout_episodes_are_braxs_own_steps(brax_model):
    """Episodes that ``rollout`` runs through the adapter, replayed action by action in Brax's own
    ``reset`` / ``step`` with the keys the rollout documents: the same observations, rewards and
    end. Fails if the adapter misread ``done`` (terminated), the horizon, or the reset's key."""
    env, policy = brax_model.env, brax_model.policy
    raw = brax_envs.get_environment(NAME, backend=BACKEND)
    assert env.continuous and env.action_size == raw.action_size and env.obs_size == raw.observation_size
    theta = 3.0 * policy.init(jax.random.key(0))  # a wide policy: some episodes fall before the horizon
    key, E = jax.random.key(1), 3
    traj = jax.tree.map(np.asarray, cm.rollout(env, policy, theta, key, E))  # numpy: no eager op a step
    lengths = traj.lengths
    assert (lengths >= 1).all()
    k_reset = jax.random.split(key, 3)[0]
    reset, step = jax.jit(raw.reset), jax.jit(raw.step)
    for e in range(E):
        s = reset(jax.random.split(k_reset, E)[e])
        for t in range(int(lengths[e])):
            np.testing.assert_allclose(np.asarray(traj.obs[e, t]), np.asarray(s.obs), atol=2e-4)  # float32 drift: two programs
            s = step(s, traj.actions[e, t])
            assert float(traj.rewards[e, t]) == pytest.approx(float(s.reward), abs=1e-5)
            if t < lengths[e] - 1:
                assert float(s.done) == 0.0
        np.testing.assert_allclose(np.asarray(traj.final_obs[e]), np.asarray(s.obs), atol=2e-4)  # float32 drift: two programs
        fell = float(s.done) > 0.5
        assert bool(traj.terminated[e]) == fell
        assert bool(traj.truncated[e]) == (not fell and lengths[e] == env.max_steps)


def test_a_brax_model_samples_and_scores(brax_model):
    result = cm.sample(brax_model.algorithm(), jax.random.key(2), num_chains=2, num_steps=5, progress=False)
    assert result.positions.shape == (2, 5, brax_model.policy.num_params)
    assert np.isfinite(np.asarray(result.infos.current_log_estimate)).all()
    # 3 episodes: the replay test's rollout program (a second one, for 4, traced and compiled Brax for ~24 s)
    returns = brax_model.evaluate(result.final_state.position[0], jax.random.key(3), 3)
    assert returns.shape == (3,) and (np.asarray(returns) >= 1).all()


def test_bad_brax_names_are_one_line_errors():
    with pytest.raises(ValueError, match="unknown Brax environment"):
        cm.envs.make("brax:nope")
    with pytest.raises(ValueError, match="no known solved threshold"):
        models.get("brax:reacher")


@pytest.mark.slow  # about 1-2 min on this CPU: each of the report's evaluations compiles Brax's step again
def test_a_brax_task_runs_from_the_command_line_with_a_report(tmp_path, capsys):
    from cameo_mcmc import cli

    out = tmp_path / "run"
    rc = cli.main(["run", f"brax:{NAME}", "--env-param", f"backend={BACKEND}", "--env-param", "max_steps=60",
                   "--chains", "2", "--steps", "4", "--num-episodes", "2", "--no-compare", "--out", str(out)])
    printed = capsys.readouterr()
    assert rc == 0, printed.err
    assert (out / "samples.nc").exists() and (out / "report.html").exists()
    assert "mean_action_return" in printed.out
