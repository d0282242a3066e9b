"""Portfolio: export a run's distinct policies, load one, replay it in gymnasium's own env."""

import json

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import cli
from cameo_mcmc import models
from cameo_mcmc import diagnostics as dg


@pytest.fixture(scope="module")
def cartpole_run(tmp_path_factory):
    model = models.get("cartpole")
    res = cm.sample(cm.mcwm(model, num_episodes=4), jax.random.key(3), num_chains=2, num_steps=40,
                    progress=False)
    folder = tmp_path_factory.mktemp("run")
    dg.save(dg.to_inference_data(res, model, seed=3), folder / "samples.nc")
    return folder


def _replay(env, pol, model, theta, seed, uniforms=None):
    """One gymnasium episode of the loaded policy, and our JAX env and policy stepped from the
    same physical state at every step (float64 gymnasium and float32 JAX drift apart after
    ~200 chaotic CartPole steps, so each step restarts from gymnasium's state): the JAX
    policy's action (greedy, or by inverse CDF of the same uniform) and the JAX env's reward
    and flags must equal gymnasium's. Returns (gymnasium return, JAX return, steps)."""
    step = jax.jit(model.env.step)
    probs = jax.jit(lambda s: jax.nn.softmax(model.policy.logits(jnp.asarray(theta), model.env.observe(s))))
    obs, _ = env.reset(seed=seed)
    g_total = j_total = 0.0
    for t in range(model.env.max_steps):
        state = model.env.from_physics(np.asarray(env.unwrapped.state))
        p = np.asarray(probs(state))
        a_jax = int(np.argmax(p)) if uniforms is None else int(np.sum(uniforms[t] > np.cumsum(p)[:-1]))
        a = pol(obs)
        assert a == a_jax, (seed, t)
        obs, r, term, trunc, _ = env.step(a)
        _, _, r_jax, term_jax, _ = step(jax.random.key(0), state, a_jax)
        assert bool(term_jax) == term, (seed, t)
        g_total, j_total = g_total + r, j_total + float(r_jax)
        if term or trunc:
            return g_total, j_total, t + 1
    raise AssertionError("gymnasium's TimeLimit did not end the episode")


def test_export_load_and_replay_in_gymnasium(cartpole_run, tmp_path, capsys):
    """Export -> load -> replay: the loaded policy in gymnasium's CartPole-v1 takes the actions
    our JAX policy takes and earns the returns our JAX env gives, step for step from the same
    states with the same action draws (guards a policy whose weights, observation conversion or
    sampling rule drift from the sampled one)."""
    out = tmp_path / "portfolio.nc"
    assert cli.main(["export", str(cartpole_run), "--out", str(out), "--episodes", "10"]) == 0
    printed = capsys.readouterr().out
    assert "distinct by visits" in printed and "wrote" in printed
    ds = cm.load_portfolio(out)
    assert ds.sizes["policy"] >= 2 and ds["theta"].shape[1] == ds.sizes["param"]
    assert np.all(np.diff(ds["mean_return"].values) <= 0), "best policy first"
    idata = dg.load(cartpole_run / "samples.nc")
    for i in range(ds.sizes["policy"]):  # provenance: the stored theta is that draw's
        c, d = int(ds["chain"][i]), int(ds["draw"][i])
        np.testing.assert_array_equal(ds["theta"].values[i], idata.posterior["theta"].values[c, d])
    model = models.get("cartpole")
    env = gym.make("CartPole-v1")
    for greedy in (True, False):
        pol = cm.load_policy(out, 0, greedy=greedy, seed=11)
        draws = np.random.default_rng(11).random(1500)  # the uniforms the policy uses, in order
        used = 0
        for seed in (0, 1, 2):
            g, j, n = _replay(env, pol, model, ds["theta"].values[0], seed,
                              None if greedy else draws[used:])
            used += 0 if greedy else n
            assert g == j == n, (greedy, seed)


def test_grid_portfolio_one_policy_per_path_and_replays_in_cliffwalking(tmp_path):
    """On the cliff the portfolio keeps one policy per greedy path, and a loaded policy walks
    that path in gymnasium's CliffWalking-v1 (Discrete cell observations converted to the
    coords the policy was sampled with; guards a one-hot/coords mix-up)."""
    model = models.get("cliff")
    res = cm.sample(cm.mcwm(model, num_episodes=4, refresh_current=False), jax.random.key(0),
                    num_chains=2, num_steps=150, progress=False)
    idata = dg.to_inference_data(res, model, seed=0)
    ds = cm.portfolio(idata, model, num_episodes=5)
    paths = list(ds["path"].values)
    assert len(paths) == len(set(paths)) >= 2
    assert ds.attrs["candidates"] > ds.sizes["policy"] or ds.attrs["candidates"] == len(paths)
    cm.save_portfolio(ds, tmp_path / "p.nc")
    env = gym.make("CliffWalking-v1")
    for i in range(min(3, len(paths))):
        pol = cm.load_policy(tmp_path / "p.nc", i, greedy=True)
        cells = [int(c) for c in paths[i].split()]
        obs, _ = env.reset(seed=0)
        walked = [int(obs)]
        for _ in range(len(cells) - 1):
            obs, _, term, _, _ = env.step(pol(obs))
            walked.append(int(obs))
        assert walked == cells, i


def test_solved_filter_and_bad_inputs(tmp_path, cartpole_run):
    idata = dg.load(cartpole_run / "samples.nc")
    ds = cm.portfolio(idata, solved=True, num_episodes=5)
    assert np.all(ds["solved"].values == 1)
    # Without deduplication the filter keeps exactly the candidates that solve (and only
    # those): a filter that dropped everything, or nothing, fails here.
    every = cm.portfolio(idata, distinct="none", num_episodes=5)
    only = cm.portfolio(idata, solved=True, distinct="none", num_episodes=5)
    assert every.sizes["policy"] == every.attrs["candidates"]
    assert only.sizes["policy"] == int(every["solved"].sum()) == every.attrs["candidates_solved"]
    assert json.loads(ds.attrs["model_options"])["preset"] == "default"
    with pytest.raises(ValueError, match="distinct='path' needs a grid"):
        cm.portfolio(idata, distinct="path")
    with pytest.raises(ValueError, match="distinct must be one of"):
        cm.portfolio(idata, distinct="cells")
    with pytest.raises(ValueError, match="not a cameo-mcmc portfolio|not a readable"):
        cm.load_portfolio(cartpole_run / "samples.nc")
    with pytest.raises(ValueError, match="policy index"):
        cm.load_policy(cm.portfolio(idata, num_episodes=5), 10_000)


def test_export_never_replaces_the_run_and_checks_its_target_first(cartpole_run, tmp_path, capsys):
    """``export RUN --out RUN/samples.nc`` replaced the run's own posterior (and ``report RUN``
    then refused the folder); an existing file was overwritten silently; ``--out /proc/x.nc``
    ended in a traceback. Each is now one line, exit 2, before any scoring; ``--force``
    overwrites a file that is not the run's."""
    before = (cartpole_run / "samples.nc").read_bytes()
    for out in (cartpole_run / "samples.nc", cartpole_run / "report.html"):
        assert cli.main(["export", str(cartpole_run), "--out", str(out), "--episodes", "2"]) == 2
        assert "the run's own files" in capsys.readouterr().err
        assert cli.main(["export", str(cartpole_run), "--out", str(out), "--episodes", "2", "--force"]) == 2
    assert (cartpole_run / "samples.nc").read_bytes() == before
    existing = tmp_path / "p.nc"
    existing.write_text("keep")
    assert cli.main(["export", str(cartpole_run), "--out", str(existing), "--episodes", "2"]) == 2
    assert "--force" in capsys.readouterr().err and existing.read_text() == "keep"
    assert cli.main(["export", str(cartpole_run), "--out", str(existing), "--episodes", "2", "--force"]) == 0
    assert cm.load_portfolio(existing).sizes["policy"] >= 1
    for bad in ("/proc/x.nc", "/sys/x.nc"):
        assert cli.main(["export", str(cartpole_run), "--out", bad, "--episodes", "2"]) == 2
        err = capsys.readouterr().err
        assert "cannot create or write there" in err and err.count("\n") == 1
