"""The long runs (``pytest -m slow``): the README's main job end to end, and the default
kernel on the gridworld at full size."""

import jax
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.cli import main
from cameo_mcmc.diagnostics.behaviour import final_policies


@pytest.mark.slow
def test_readme_main_job_runs_and_reports_final_policies(tmp_path, capsys):
    """`cameo-mcmc run cliff` with its defaults: CAMEO with the shared counts, 4 chains, exact PM
    and MCwM at the same budget, each chain's final policy on 100 episodes and the goal paths,
    in the output and report; the exploration phase said next to the diagnostics."""
    assert main(["run", "cliff", "--no-progress", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("wrote ") and "cameo-novelty on cliff: 4 chains x 16000 steps" in out
    assert "explored with its curiosity term for the first 4000 steps" in out
    assert "final policy of each chain on 100 fresh episodes" in out and "goal paths" in out
    assert "exact PM with the same budget" in out and "MCwM with the same budget" in out
    assert "Final policy of each chain" in (tmp_path / "report.html").read_text()


@pytest.mark.slow
def test_default_kernel_solves_the_gridworld():
    """8 chains of the default kernel at the default K: at least 6 end on a solved policy
    (docs/runs/status.md: 32/32 chains over seeds 31-38). Fails if a default regressed to the
    paper's box prior (4/32 there)."""
    m = models.get("gridworld")
    algo = m.algorithm()  # the default kernel, CAMEO with the shared counts
    assert algo.kernel_name == "cameo-novelty"
    res = cm.sample(algo, jax.random.key(77), num_chains=8, num_steps=m.defaults["num_steps"], progress=False)
    final = final_policies(m, np.asarray(res.final_state.position), jax.random.key(5), 100)
    assert int(final["solved_in_mean"].sum()) >= 6, final
