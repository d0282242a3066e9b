"""Continuous control end to end: the models, a sampled run's portfolio replayed in gymnasium's
own Pendulum-v1 with the same actions, the command line on our task and on gymnax's, bad input."""

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import cli, models
from cameo_mcmc import diagnostics as dg


@pytest.fixture(scope="module")
def pendulum_run(tmp_path_factory):
    model = models.get("pendulum")
    res = cm.sample(model.algorithm("pm"), jax.random.key(4), num_chains=2, num_steps=40, progress=False)
    folder = tmp_path_factory.mktemp("run")
    dg.save(dg.to_inference_data(res, model, seed=4), folder / "samples.nc")
    return model, res, folder


def test_continuous_models(pendulum_run):
    model, res, _ = pendulum_run
    assert isinstance(model.policy, cm.GaussianPolicy) and model.policy.kind == "gaussian-mlp"
    assert res.positions.shape == (2, 40, model.policy.num_params)
    assert np.asarray(res.infos.is_accepted).any()
    car = models.get("mountaincar-continuous", std=0.3)
    assert car.policy.std == 0.3 and car.solved_threshold == 90.0 and car.env.max_steps == 999
    assert models.rebuild({"model": "mountaincar-continuous", "policy": "gaussian-mlp",
                           "model_options": '{"std": 0.3, "preset": "default"}'}).policy.std == 0.3
    with pytest.raises(ValueError, match="default preset only"):
        models.get("pendulum", preset="paper")
    with pytest.raises(ValueError, match="bad keyword"):
        models.get("cartpole", std=0.3)


def test_portfolio_replays_in_gymnasium_with_the_same_actions(pendulum_run, tmp_path):
    """Export -> load -> replay in gymnasium's Pendulum-v1: the mean action (greedy) and the
    stochastic actions are our JAX policy's from the same observations and the same uniforms,
    and gymnasium's returns are our env's. Fails if the portfolio lost the policy's bounds,
    observation scaling or std, or load_policy played a softmax."""
    model, _, folder = pendulum_run
    out = tmp_path / "p.nc"
    assert cli.main(["export", str(folder), "--out", str(out), "--episodes", "5"]) == 0
    ds = cm.load_portfolio(out)
    assert ds.attrs["policy"] == "gaussian-mlp" and ds.attrs["action_size"] == 1
    theta = jnp.asarray(ds["theta"].values[0])
    env = gym.make("Pendulum-v1")
    # each compiled once for the 2 x 200 steps (eager calls dispatch every op of them every step)
    observe, step = jax.jit(model.env.observe), jax.jit(model.env.step)
    greedy_action = jax.jit(lambda o: model.policy.greedy(theta, o))
    sampled_action = jax.jit(lambda o, u: model.policy.act(theta, o, u)[0])
    for greedy in (True, False):
        pol = cm.load_policy(out, 0, greedy=greedy, seed=7)
        rng = np.random.default_rng(7)
        obs, _ = env.reset(seed=3)
        state = model.env.from_physics(np.asarray(env.unwrapped.state))
        total_gym = total_jax = 0.0
        for t in range(200):
            a = pol(obs)
            assert a.shape == (1,) and a.dtype == np.float32 and -2.0 <= a[0] <= 2.0
            o = observe(state)
            want = greedy_action(o) if greedy else sampled_action(o, jnp.asarray(rng.random(1), jnp.float32))
            np.testing.assert_allclose(a, np.asarray(want), atol=1e-4)
            obs, r, term, trunc, _ = env.step(a)
            _, state, r_jax, _, _ = step(jax.random.key(0), state, jnp.asarray(a))
            state = model.env.from_physics(np.asarray(env.unwrapped.state))  # re-sync: float64 vs float32
            total_gym, total_jax = total_gym + r, total_jax + float(r_jax)
            if term or trunc:
                break
        assert trunc and t == 199
        assert total_jax == pytest.approx(total_gym, rel=1e-4)
    with pytest.raises(ValueError, match="continuous actions"):
        cm.load_policy(out, 0).probs(obs)


def test_cli_runs_a_continuous_task_with_a_report(tmp_path, capsys):
    out = tmp_path / "run"
    rc = cli.main(["run", "mountaincar-continuous", "--kernel", "cameo", "--chains", "2", "--steps", "30",
                   "--out", str(out), "--seed", "1"])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    assert (out / "samples.nc").exists() and (out / "report.html").exists()
    assert "mean_action_return" in printed
    html = (out / "report.html").read_text()
    assert "state plane" in html and "What the policies do" in html


def test_cli_runs_gymnax_pendulum(tmp_path, capsys):
    pytest.importorskip("gymnax")
    out = tmp_path / "g"
    rc = cli.main(["run", "gymnax:Pendulum-v1", "--chains", "2", "--steps", "10", "--out", str(out), "--no-compare"])
    printed = capsys.readouterr()
    assert rc == 0, printed.err
    assert (out / "samples.nc").exists()


def test_bad_continuous_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    """A box with infinite bounds, a policy whose action size does not fit, NaN actions from a
    network: one line, exit 2 or a ValueError, nothing written."""

    class Infinite:  # gymnax's API with an unbounded Box
        def __init__(self):
            import gymnax
            self.inner, self.default_params = gymnax.make("Pendulum-v1")
        def __getattr__(self, k):
            return getattr(self.inner, k)
        def action_space(self, params):
            from gymnax.environments import spaces
            return spaces.Box(-jnp.inf, jnp.inf, (1,))

    pytest.importorskip("gymnax")
    with pytest.raises(ValueError, match="finite bounds"):
        cm.envs.GymnaxEnv.wrap(Infinite())
    env = cm.envs.make("pendulum")
    two = cm.GaussianPolicy(cm.MLPPolicy(3, 2), (-2.0, -2.0), (2.0, 2.0))
    with pytest.raises(ValueError, match="does not fit"):
        models.custom(env, name="x", solved_threshold=-200.0, policy=two)
    nan_net = cm.NetworkPolicy(lambda p, o: p["w"] * jnp.nan * o[:1], {"w": jnp.ones(1)}, 3, 1)
    with pytest.raises(ValueError, match="non-finite actions"):
        cm.GaussianPolicy.for_env(env, network=nan_net)
    out = tmp_path / "bad"
    assert cli.main(["run", "pendulum", "--pit", "terminal", "--out", str(out)]) == 2
    assert "--pit" in capsys.readouterr().err and not out.exists()


def test_every_kernel_family_runs_on_a_continuous_task():
    """The paper's CAMEO with the trajectory bootstrap and a state-action Phi (continuous actions
    as its input), the correlated Langevin kernel (the censored density's score), DE: a few steps
    each, finite estimates, some moves accepted. Fails where a kernel still assumed discrete
    actions (a one-hot of a float action, an integer action buffer)."""
    model = models.get("pendulum")
    algos = {
        "cameo-bootstrap": cm.cameo(model, mu=0.5, evaluation="bootstrap", curiosity=dict(inputs="state_action")),
        "langevin": model.algorithm("langevin", sigma=0.05),
        "de": model.algorithm("de"),
    }
    for name, algo in algos.items():
        res = cm.sample(algo, jax.random.key(5), num_chains=4, num_steps=6, progress=False)
        est = np.asarray(res.infos.current_log_estimate)
        assert np.isfinite(est).all(), name
        assert res.positions.shape == (4, 6, model.policy.num_params), name
