"""gymnax environments through the adapter: gymnax's own transitions, our own CartPole's and
Acrobot's, and sampling inside the compiled program (the optional extra ``[gymnax]``)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

gymnax = pytest.importorskip("gymnax")

import cameo_mcmc as cm  # noqa: E402
from cameo_mcmc import models  # noqa: E402
from cameo_mcmc.envs import GymnaxEnv  # noqa: E402


@pytest.mark.parametrize("name", ["CartPole-v1", "MountainCar-v0", "DeepSea-bsuite"])
def test_rollout_episodes_are_gymnaxs_own_transitions(name):
    """Episodes that ``rollout`` runs through the adapter, replayed action by action in gymnax's
    own ``reset_env`` / ``step_env`` with the keys the rollout documents: the same observations,
    rewards and end. Fails if the adapter let gymnax's auto-reset start a new episode, or
    misread the flags or the keys."""
    env = cm.envs.make(f"gymnax:{name}")
    raw, params = gymnax.make(name)
    policy = cm.MLPPolicy.for_env(env, init_scale=2.0)
    theta = policy.init(jax.random.key(0))
    key, E = jax.random.key(1), 3
    traj = jax.tree.map(np.asarray, cm.rollout(env, policy, theta, key, E))  # numpy: no eager op a step
    k_reset, _, k_env = jax.random.split(key, 3)
    reset_env, step_env = jax.jit(raw.reset_env), jax.jit(raw.step_env)  # compiled once, not op by op
    step_keys = jax.jit(lambda t: jax.random.split(jax.random.fold_in(k_env, t), E))
    for e in range(E):
        obs, state = reset_env(jax.random.split(k_reset, E)[e], params)
        steps = int(traj.lengths[e])
        assert steps >= 1
        for t in range(steps):
            np.testing.assert_allclose(traj.obs[e, t], np.ravel(obs), atol=1e-6)
            obs, state, reward, done, _ = step_env(step_keys(t)[e], state, traj.actions[e, t], params)
            assert float(traj.rewards[e, t]) == pytest.approx(float(reward))
            assert bool(done) == (t == steps - 1), (e, t)
        np.testing.assert_allclose(np.asarray(traj.final_obs[e]), np.ravel(obs), atol=1e-6)
        horizon = t + 1 >= env.max_steps
        assert bool(traj.truncated[e]) == (horizon and not bool(traj.terminated[e]))


def test_gymnax_cartpole_and_acrobot_are_ours_transition_for_transition():
    """Three implementations, one behaviour: from the same physical state and action, gymnax's
    CartPole-v1 and Acrobot-v1 through the adapter step as our own cartpole and acrobot (which
    equal gymnasium's, tests/envs/test_cartpole.py)."""
    rng = np.random.default_rng(0)
    for name, ours in (("CartPole-v1", "cartpole"), ("Acrobot-v1", "acrobot")):
        theirs, mine = cm.envs.make(f"gymnax:{name}"), cm.envs.make(ours)
        assert (theirs.obs_size, theirs.num_actions, theirs.max_steps) == (mine.obs_size, mine.num_actions,
                                                                            mine.max_steps)
        _, g_state = theirs.reset(jax.random.key(0))
        for trial in range(40):
            physics = rng.uniform(-0.2, 0.2, 4) if ours == "cartpole" else rng.uniform(-1.0, 1.0, 4)
            a = int(rng.integers(mine.num_actions))
            fields = ("x", "x_dot", "theta", "theta_dot") if ours == "cartpole" else (
                "joint_angle1", "joint_angle2", "velocity_1", "velocity_2")
            gs = g_state.replace(**{f: jnp.float32(v) for f, v in zip(fields, physics)}, time=0)
            o1, _, r1, term1, trunc1 = theirs.step(jax.random.key(trial), gs, a)
            o2, _, r2, term2, trunc2 = mine.step(jax.random.key(trial), mine.from_physics(physics), a)
            np.testing.assert_allclose(np.asarray(o1), np.asarray(o2), atol=1e-5, err_msg=f"{name} {physics} {a}")
            assert float(r1) == float(r2) and bool(term1) == bool(term2) and bool(trunc1) == bool(trunc2)


def test_a_kernel_samples_a_gymnax_env_inside_one_program():
    """The exact pseudo-marginal kernel on gymnax's MountainCar-v0: the chains run (one
    compiled program), every step's env steps are counted, returns are the task's (-1 a step)."""
    env = cm.envs.make("gymnax:MountainCar-v0")
    policy = cm.MLPPolicy.for_env(env)
    model = models.Model(name="mountaincar", env=env, policy=policy, prior="normal:1",
                         defaults=dict(sigma=0.3, temperature=10.0, num_episodes=2, gamma=1.0, num_steps=3))
    r = cm.sample(model.algorithm("pm"), jax.random.key(0), num_chains=2, num_steps=3, progress=False)
    assert r.positions.shape == (2, 3, policy.num_params)
    steps = np.asarray(r.infos.env_steps)
    assert (steps > 0).all() and (steps <= 2 * env.max_steps).all()
    ret = np.asarray(r.infos.proposal_aux.mean_return)
    assert ((ret >= -env.max_steps) & (ret <= 0)).all()


@pytest.mark.parametrize("make,match", [
    (lambda: cm.envs.make("gymnax:Pong-v0"), "unknown gymnax environment"),
    (lambda: cm.envs.make("gymnax:CartPole-v1", max_episode_steps=3), "bad parameter"),
    (lambda: GymnaxEnv.wrap(object()), "gymnax's API"),
])
def test_bad_gymnax_input_is_one_line(make, match):
    with pytest.raises(ValueError, match=match) as e:
        make()
    assert "\n" not in str(e.value)


def test_cli_runs_a_gymnax_model_and_rebuilds_its_report(tmp_path, capsys):
    """``cameo-mcmc run gymnax:MountainCar-v0``: samples.nc and a report, the final policies
    scored on fresh episodes against gymnasium's threshold (-110), the MCwM comparison; ``report``
    rebuilds the model from the run (its name and threshold). Unknown names and thresholds are
    one line, exit 2."""
    from cameo_mcmc import diagnostics
    from cameo_mcmc.cli import main

    out = tmp_path / "mc"
    assert main(["run", "gymnax:MountainCar-v0", "--chains", "2", "--steps", "6", "--num-episodes", "2",
                 "--no-progress", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "final policy of each chain on 100 fresh episodes (solved: mean return >= -110" in printed
    assert "MCwM with the same budget" in printed
    idata = diagnostics.load(out / "samples.nc")
    assert idata.posterior.attrs["model"] == "gymnax:MountainCar-v0"
    assert diagnostics.model_from_idata(idata).solved_threshold == -110.0
    (out / "report.html").unlink()
    assert main(["report", str(out)]) == 0 and (out / "report.html").exists()
    for argv, match in ((["run", "gymnax:Nope-v0"], "unknown gymnax environment"),
                        (["run", "gymnax:DeepSea-bsuite"], "no known solved threshold"),
                        (["run", "cliff", "--solved-threshold", "3"], "--solved-threshold is for")):
        assert main(argv + ["--out", str(tmp_path / "x"), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1
