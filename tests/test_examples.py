"""The examples run (small budgets) and do what they say."""

import importlib.util
from pathlib import Path

import jax
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_kernel_from_script(capsys):
    state = load("kernel_from_script").main(["--steps", "20", "--model", "gridworld"])
    out = capsys.readouterr().out
    assert "final policy" in out and state.position.shape == (2 * 8 + 8 + 8 * 4 + 4,)


def test_numpyro_mcmc(capsys):
    idata = load("numpyro_mcmc").main(["--samples", "10", "--chains", "2", "--model", "cliff"])
    assert idata.posterior["theta"].shape[:2] == (2, 10)
    assert np.isfinite(idata.sample_stats["log_estimate"].values).all()
    assert "acceptance per chain" in capsys.readouterr().out


@pytest.mark.slow  # CAMEO on the cliff: the kernel's own tests cover it; run with -m slow
def test_cameo_cliff(tmp_path, capsys):
    idata = load("cameo_cliff").main(["--steps", "30", "--chains", "2", "--out", str(tmp_path)])
    assert (tmp_path / "samples.nc").exists()
    # the exploration phase (its quarter of the run) is warmup: the posterior holds the rest
    assert idata.posterior["theta"].shape[:2] == (2, 23) and idata.warmup_posterior.sizes["draw"] == 7
    out = capsys.readouterr().out
    assert "retained policies" in out and "final policy of each chain" in out


@pytest.mark.slow  # the same code path as tests/cli/test_cli.py::test_compare_prints_and_writes_the_table
def test_compare_mcwm_cameo(tmp_path, capsys):
    rc = load("compare_mcwm_cameo").main(["gridworld", "--budget", "15000", "--chains", "2",
                                           "--out", str(tmp_path)])
    assert rc == 0 and (tmp_path / "compare.csv").exists()


@pytest.mark.slow  # four models' default-size compilations; run with -m slow
def test_paper_figures(tmp_path):
    written = load("paper_figures").main(["--out", str(tmp_path), "--chains", "2", "--steps", "15"])
    names = {p.rsplit("/", 1)[-1].split("_")[0] for p in written}
    assert {"fig1", "fig2", "fig3", "fig4"} <= names
    assert all((tmp_path / p.rsplit("/", 1)[-1]).stat().st_size > 1000 for p in written)


def test_sparse_gymnax_counts_goals_and_budgets(capsys):
    """The MountainCar / DeepSea comparison at a toy size: every method's row, the baselines at
    CAMEO's env-step budget (within a segment), and a goal counted only where an episode beat the
    plateau. Fails if the baselines ran another budget or the goal test read the wrong field."""
    pytest.importorskip("gymnax")
    mod = load("sparse_gymnax")
    rows = mod.main(["deepsea", "--size", "4", "--seeds", "1", "--steps", "40", "--chains", "2"])
    assert set(rows) == {"cameo", "pm", "mcwm"}
    budget = rows["cameo"][0]["env"]
    for method in ("pm", "mcwm"):  # sample_budget overshoots by less than one segment of 25 steps
        assert budget <= rows[method][0]["env"] <= budget + 25 * 2 * 2 * 10 * 5
    for r in (x[0] for x in rows.values()):
        assert np.all(np.isnan(r["first"]) == ~r["reached"])
    out = capsys.readouterr().out
    assert "over all seeds" in out and "cameo: reached" in out


# 4 chains x 3000 steps of the mountain car: a run, not a compile (8 programs). XLA's default settings
# (a subprocess) run it in about 0.6x the time the suite's fast-compile flags take, import included.
@pytest.mark.default_compiler
def test_readme_continuous_control_script():
    """The README's continuous-control script, as written there: the mountain car's default model
    sampled, and a Gaussian policy over gymnax's Pendulum. Fails if the README drifted from the
    API or the default kernel stopped moving."""
    pytest.importorskip("gymnax")
    import re

    readme = (EXAMPLES.parent / "README.md").read_text()
    block = re.search(r"Continuous control:.*?```python\n(.*?)```", readme, re.S).group(1)
    ns = {"jax": jax, "cm": cm, "models": models}
    exec(compile(block, "README.md", "exec"), ns)
    result, policy = ns["result"], ns["policy"]
    assert result.positions.shape[:2] == (4, 3000)
    assert np.asarray(result.infos.is_accepted).mean() > 0.02
    assert isinstance(policy, cm.GaussianPolicy) and policy.mean_network.hidden == (16,)
