"""The reproduction harness: its statistics, its verdicts and one end-to-end quick run."""

import json

import numpy as np
import pytest

from cameo_mcmc.study import reproduce as rp
from cameo_mcmc.study import variants
from cameo_mcmc.cli import main


def test_wilson_interval_against_scipy():
    """Wilson 90 % intervals, checked against scipy's binomtest; fails if the normal
    approximation (which gives [1, 1] at 8/8) or a 95 % z slipped in."""
    from scipy.stats import binomtest

    for k, n in ((8, 8), (4, 8), (0, 8), (3, 4)):
        ci = binomtest(k, n).proportion_ci(confidence_level=0.9, method="wilson")
        p, lo, hi = rp.wilson(k, n)
        assert p == k / n and lo == pytest.approx(ci.low, abs=1e-9) and hi == pytest.approx(ci.high, abs=1e-9)
    assert rp.wilson(8, 8)[1] < 1.0
    assert np.isnan(rp.wilson(0, 0)[0])


def test_variant_ids_are_unique_and_budgets_refer_to_them():
    """Every row of a model has its own id, and a row run at another's budget names an id of its
    model that comes before it. Fails on a typo in a budget_of (the row would run unbudgeted)."""
    rows = variants.variants()
    seen = {}
    for v in rows:
        assert v.id not in seen.setdefault(v.model, set()), v
        if v.budget_of is not None:
            assert v.budget_of in seen[v.model], v
        seen[v.model].add(v.id)


def test_a_default_sampled_by_populations_gives_the_study_chains():
    """Acrobot's default kernel is tempered SMC, which ``cm.sample`` refuses: the study's default
    row runs the chains' kernel (exact PM) under its own id (fails if the row passed the SMC kernel
    to the chains' driver, or the claims looked it up under another id)."""
    from cameo_mcmc.kernels.specs import SPECS

    rows = {(v.model, v.id): v for v in variants.variants(grids=())}
    row = rows[("acrobot", variants.default_id("acrobot"))]
    assert row.kernel == "pm" and SPECS[row.kernel].driver == "sample"
    assert rows[("cartpole", variants.default_id("cartpole"))].kernel == "pm"


def test_mean_interval_is_student_t():
    m, lo, hi = rp.mean_interval([1.0, 2.0, 3.0, 4.0])
    assert m == 2.5 and (hi - lo) / 2 == pytest.approx(2.3534 * np.std([1, 2, 3, 4], ddof=1) / 2, rel=1e-3)
    assert np.isnan(rp.mean_interval([np.nan])[0])


def _row(model, vid, solved, n=8, cosine=(0.5, 0.4, 0.6), ret=(-2.0, -3.0, -1.0)):
    return dict(model=model, id=vid, label=vid, solved=rp.wilson(solved, n), late_solved=(0.5, 0.4, 0.6),
                cosine=cosine, final_mean_return=ret, mh_steps=200)


def test_claim_verdicts_follow_the_figures():
    """A CAMEO row far ahead of MCwM is 'reproduced', a tie is not; acrobot's -80 is judged
    on its interval. Fails if the verdicts were fixed strings."""
    rows = [
        _row("cliff", variants.CAMEO_DEFAULT, 8, cosine=(0.1, 0.05, 0.15)),
        _row("cliff", variants.MCWM_DEFAULT, 0, cosine=(0.5, 0.4, 0.6)),
        _row("gridworld", variants.CAMEO_DEFAULT, 3),
        _row("gridworld", variants.MCWM_DEFAULT, 3),
        _row("acrobot", variants.MCWM_PAPER, 0, ret=(-95.0, -100.0, -90.0)),
    ]
    got = {c["claim"]: c["verdict"] for c in rp.claims(rows)}
    cliff = [v for k, v in got.items() if k.startswith("cliff: CAMEO solves")]
    grid = [v for k, v in got.items() if k.startswith("gridworld: CAMEO solves")]
    corr = [v for k, v in got.items() if k.startswith("cliff: CAMEO's retained theta")]
    acro = [v for k, v in got.items() if k.startswith("Acrobot")]
    assert cliff == ["reproduced"] and grid == ["not reproduced"] and corr == ["reproduced"]
    assert acro == ["not reproduced"]


@pytest.mark.slow  # a minute of sampling; the study's pieces are the tests above
def test_reproduce_quick_end_to_end(tmp_path, capsys):
    """`cameo-mcmc reproduce --quick` on a subset: the files, the claims and targets tables,
    per-chain figures from real chains at one env-step budget for every grid row, and the
    main job repeated. Fails if a row skipped the budget, lost its chains, or a table broke."""
    out = tmp_path / "rep"
    assert main(["reproduce", "--quick", "--models", "cliff", "--groups", "default",
                 "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    md = (out / "reproduction.md").read_text()
    assert "## The paper's claims" in md and "## The project's targets" in md
    assert "cameo-mcmc reproduce --quick" in md and "`cameo-mcmc run cliff` (cameo-novelty, 4 chains" in md
    html = (out / "reproduction.html").read_text()
    assert html.startswith("<!doctype html>") and "<table>" in html
    data = json.loads((out / "reproduction.json").read_text())
    rows = data["rows"]
    # the default group: MCwM, exact PM, the default CAMEO (shared counts), CAMEO with the paper's Phi
    assert [r["kernel"] for r in rows] == ["mcwm", "pm", "cameo", "cameo"]
    assert rows[2]["id"] == variants.CAMEO_DEFAULT and "Phi" in rows[3]["label"]
    for r in rows:
        assert r["chains"] == rp.QUICK.seeds == len(r["per_chain"]["final_mean_return"])
        # Every grid row spends the budget or hits the MH-step cap, never stops early.
        assert (r["env_steps"] >= rp.QUICK.seeds * rp.QUICK.grid_budget["cliff"]
                or r["mh_steps"] >= rp.QUICK.max_steps)
        assert r["preset"] == "default" and r["env"]["pit"] == "restart"
        assert "paths" in r and r["paths"]["shortest_total"] == 1
    # every claim is printed with the verdict its figures give (not only its label)
    assert data["claims"]
    for c in data["claims"]:
        line = next(line for line in printed.splitlines() if c["claim"] in line)
        assert f"| {c['verdict']} |" in line, (c, line)
    job = data["main_job"]
    assert job["kernel"] == "cameo-novelty" and len(job["solved_per_run"]) == rp.QUICK.main_job_runs
    assert {t["verdict"] for t in data["targets"]} <= {"met", "not met"}
    # Re-rendering from the JSON gives the same page (the JSON holds everything it shows).
    rp.rewrite(str(out))
    assert (out / "reproduction.md").read_text() == md
    assert main(["reproduce", "--quick", "--models", "nope"]) == 2


@pytest.mark.slow
def test_reproduce_quick_tempering_rows(tmp_path):
    """The study's tempering group: pt-pm, then exact PM and MCwM at pt-pm's env-step budget
    (adaptation included) and its T; fails if the baselines ran at another budget."""
    out = tmp_path / "rep"
    assert main(["reproduce", "--quick", "--models", "gridworld", "--groups", "tempering",
                 "--out", str(out), "--no-progress"]) == 0
    rows = json.loads((out / "reproduction.json").read_text())["rows"]
    assert [r["kernel"] for r in rows] == ["pt-pm", "pm", "mcwm"]
    pt_steps = rows[0]["env_steps"]
    assert rows[0]["hyper"]["temperature"] == 0.5 and len(rows[0]["hyper"]["betas"]) == 12
    for r in rows[1:]:
        assert r["hyper"]["temperature"] == 0.5
        assert pt_steps <= r["env_steps"] <= pt_steps * 1.5 + 10_000
