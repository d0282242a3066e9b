import json
import subprocess
import sys

import pytest

from cameo_mcmc import diagnostics
from cameo_mcmc.cli import main


def test_demo_prints_a_row_per_env(capsys):
    assert main(["demo", "--chains", "2", "--episodes", "3"]) == 0
    out = capsys.readouterr().out
    for name in ("cartpole", "acrobot", "cliff", "gridworld"):
        assert name in out


def test_run_prints_per_chain_table(capsys, tmp_path):
    assert main(["run", "gridworld", "--kernel", "mcwm", "--chains", "2", "--steps", "5",
                 "--num-episodes", "3", "--no-progress", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "acceptance" in out and "final policy of each chain on 100 fresh episodes" in out
    assert "solved in mean: " in out and "goal paths of the final policies" in out
    # One row per chain in the chain table and in the final-policy table; then the validated best
    before, best = out.split("best retained policy per goal path")
    assert len([row for row in before.splitlines() if row.strip().startswith(("0 ", "1 "))]) == 4
    assert "validated_mean" in best or ": none" in best.splitlines()[0]


def test_bad_input_is_one_line_and_status_2(capsys):
    assert main(["run", "nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown model" in err and "Traceback" not in err
    assert main(["run", "cliff", "--sigma", "-1", "--no-progress"]) == 2
    assert "sigma must be > 0" in capsys.readouterr().err
    assert main(["run", "cliff", "--chains", "0"]) == 2
    assert main(["run", "cartpole", "--pit", "restart", "--no-progress"]) == 2
    assert "grid option" in capsys.readouterr().err
    assert main(["run", "cliff", "--prior", "box:-1", "--no-progress"]) == 2
    assert "prior" in capsys.readouterr().err
    assert main(["run", "cliff", "--kernel", "pm", "--mu", "0.5", "--no-progress"]) == 2
    assert "is not an option of --kernel" in capsys.readouterr().err
    assert main(["run", "cartpole", "--kernel", "pm", "--engine", "async", "--no-progress"]) == 2
    assert "engine must be one of auto, lockstep, pool" in capsys.readouterr().err
    assert main(["run", "cartpole", "--kernel", "cameo-paper", "--engine", "pool", "--no-progress"]) == 2
    assert "keeps no trajectories" in capsys.readouterr().err


def test_help_on_every_command(capsys):
    r = subprocess.run([sys.executable, "-m", "cameo_mcmc.cli", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "usage" in r.stdout  # the module runs as a program
    for args in (["demo"], ["run"], ["report"], ["export"], ["tune"], ["compare"], ["bench"], ["reproduce"]):
        try:
            main([*args, "--help"])
        except SystemExit as e:
            assert e.code == 0, args
        assert "usage: cameo-mcmc " + args[0] in capsys.readouterr().out


def test_run_writes_samples_and_report_then_report_rebuilds(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "gridworld", "--kernel", "cameo", "--chains", "2", "--steps", "30",
                 "--num-episodes", "4", "--out", str(out), "--no-progress"]) == 0
    assert (out / "samples.nc").exists() and (out / "report.html").exists()
    text = capsys.readouterr().out
    # the grids' CAMEO: a shared novelty for the first quarter (8 of 30 steps, rounded), then the exact chain
    assert "r_hat" in text and "note: CAMEO explored with its curiosity term for the first 8 steps" in text
    html = (out / "report.html").read_text()
    assert "exact PM with the same budget" in text and "MCwM with the same budget" in text
    assert "cameo-novelty vs MCwM" in html
    assert "Final policy of each chain" in html
    (out / "report.html").unlink()
    assert main(["report", str(out)]) == 0
    assert (out / "report.html").exists()


def test_report_and_compare_bad_input(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nope")]) == 2
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2
    assert "has no samples.nc" in capsys.readouterr().err
    bad = tmp_path / "bad.nc"
    bad.write_text("x")
    assert main(["report", str(bad)]) == 2
    assert main(["compare", "gridworld", "--budget", "10"]) == 2
    assert "smaller than one step" in capsys.readouterr().err
    assert main(["run", "cliff", "--kernel", "mcwm", "--mu", "0.3", "--no-progress"]) == 2


@pytest.mark.slow  # run's comparison takes the same path (sample_at_budget, comparison_row)
def test_compare_prints_and_writes_the_table(tmp_path, capsys):
    assert main(["compare", "gridworld", "--budget", "20000", "--chains", "2", "--no-progress",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "solved_fraction" in out and "cameo" in out and "mcwm" in out
    assert (tmp_path / "compare.csv").exists()
    assert (tmp_path / "gridworld-cameo" / "report.html").exists()


def test_run_parallel_tempering_reports_ladder_swaps_and_round_trips(tmp_path, capsys):
    """``run --kernel pt-pm``: the ladder is adapted, the summary and the report show the
    levels, swap rates and round trips, and the comparison holds the single-temperature PM
    run and MCwM at the same env-step budget (adaptation included)."""
    out = tmp_path / "pt"
    assert main(["run", "cliff", "--kernel", "pt-pm", "--levels", "3", "--adapt-rounds", "1",
                 "--chains", "2", "--steps", "6", "--num-episodes", "3", "--out", str(out),
                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "pt-pm on cliff" in text and "round trips" in text and "swap rate" in text
    assert "exact PM with the same budget" in text and "MCwM with the same budget" in text
    html = (out / "report.html").read_text()
    assert "Parallel tempering" in html and "Round trips" in html and "Ladder adaptation" in html
    from cameo_mcmc.diagnostics import load

    idata = load(out / "samples.nc")
    assert idata.sample_stats["swap_rate"].shape == (2, 6, 2)
    assert list(idata.sample_stats["level"].values)[-1] == 1.0
    assert main(["run", "cliff", "--kernel", "pm", "--levels", "3", "--no-progress"]) == 2
    assert "(it is an option of --kernel pt-pm, pt-mcwm, pt-cameo)" in capsys.readouterr().err
    assert main(["run", "cliff", "--kernel", "pt-pm", "--levels", "0", "--no-progress"]) == 2


def test_run_output_is_checked_before_sampling(tmp_path, capsys):
    """``--out`` naming a file failed with a traceback after sampling, and an existing run
    was overwritten silently; both are now one-line errors (exit 2) before any sampling,
    ``--force`` overwrites; a negative seed is refused."""
    f = tmp_path / "a_file"
    f.write_text("x")
    args = ["run", "cliff", "--kernel", "pm", "--chains", "1", "--steps", "2", "--num-episodes", "2",
            "--no-progress", "--no-compare"]
    assert main(args + ["--out", str(f)]) == 2
    assert "is a file" in capsys.readouterr().err
    run_dir = tmp_path / "run"
    assert main(args + ["--out", str(run_dir)]) == 0
    before = (run_dir / "samples.nc").stat().st_mtime_ns
    assert main(args + ["--out", str(run_dir)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (run_dir / "samples.nc").stat().st_mtime_ns == before
    assert main(args + ["--out", str(run_dir), "--force"]) == 0
    assert main(args + ["--out", str(tmp_path / "s"), "--seed", "-1"]) == 2
    assert "--seed must be an integer >= 0" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


RESULTS_FIRST = ["--chains", "2", "--steps", "3", "--num-episodes", "2", "--no-progress", "--no-compare"]


def test_results_are_on_disk_before_the_report_can_fail(tmp_path, capsys):
    """A report that cannot be written (its path made a folder) leaves samples.nc loadable,
    prints one warning line naming what failed and where the samples are, exits 3, and
    ``report RUN`` rebuilds the report once the path is free."""
    import arviz as az

    out = tmp_path / "run"
    (out / "report.html").mkdir(parents=True)  # the report's path cannot be a file
    assert main(["run", "gridworld", "--kernel", "pm", *RESULTS_FIRST, "--out", str(out), "--force"]) == 3
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("warning: the report failed") and "samples.nc" in lines[0], err
    assert "Traceback" not in err
    idata = az.from_netcdf(out / "samples.nc")
    assert idata.posterior["theta"].shape[:2] == (2, 3) and (out / "run.json").exists()
    (out / "report.html").rmdir()
    assert main(["report", str(out)]) == 0
    assert (out / "report.html").is_file()


@pytest.mark.parametrize("argv", [
    ["run", "cliff", "--kernel", "pt-pm", "--levels", "1", "--adapt-rounds", "1"],  # a traceback in the ladder's adaptation
    ["run", "gridworld", "--kernel", "pm", "--num-episodes", "2000"],  # the KDE's 'Too many bins' after sampling
], ids=["pt-pm one level", "huge N"])
def test_former_tracebacks_are_runs_now(argv, tmp_path, capsys):
    """Cases that sampled and then died with a traceback: now a run whose samples load, with
    no warning line at all."""
    import arviz as az

    out = tmp_path / "run"
    args = ["--chains", "2", "--steps", "3", "--no-progress", "--no-compare"]
    if "--num-episodes" not in argv:
        args += ["--num-episodes", "2"]
    assert main(argv + args + ["--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err and "warning" not in err, err
    assert az.from_netcdf(out / "samples.nc").posterior["theta"].shape[0] == 2


def test_an_out_the_system_refuses_fails_before_sampling(capsys):
    """/proc refuses new folders even to root: the probe write catches it before any work
    (the old check only looked at the parent's permission bits and lost the run)."""
    assert main(["run", "cliff", *RESULTS_FIRST, "--out", "/proc/cameo-mcmc-test/run"]) == 2
    err = capsys.readouterr().err
    assert "cannot create or write" in err and len(err.strip().splitlines()) == 1


def test_compilation_cache_folder(monkeypatch, tmp_path):
    """The command line keeps compiled programs in ``$XDG_CACHE_HOME/cameo-mcmc/jax`` unless
    ``JAX_COMPILATION_CACHE_DIR`` says otherwise (empty: none). Fails if the CLI overrode the
    user's folder (the tests' own cache among them) or ignored an opt-out."""
    import jax

    from cameo_mcmc.cli import compilation_cache

    before = jax.config.jax_compilation_cache_dir
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "mine"))
    assert compilation_cache() == str(tmp_path / "mine")
    assert jax.config.jax_compilation_cache_dir == before  # jax reads the variable itself
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", "")
    assert compilation_cache() is None
    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    try:
        jax.config.update("jax_compilation_cache_dir", None)
        assert compilation_cache() == str(tmp_path / "cameo-mcmc" / "jax")
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "cameo-mcmc" / "jax")
        jax.config.update("jax_compilation_cache_dir", None)
        blocked = tmp_path / "file"
        blocked.write_text("")  # a file where the folder would go: no cache, no error per compile
        monkeypatch.setenv("XDG_CACHE_HOME", str(blocked))
        assert compilation_cache() is None and jax.config.jax_compilation_cache_dir is None
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


def test_run_cameo_with_a_shared_novelty_knows_its_exploration_phase(tmp_path, capsys):
    """``run cliff`` (the grids' default CAMEO) with ``--steps`` and no ``--explore-steps``
    explores for the model's quarter of the run; samples.nc keeps that phase in its warmup
    groups, run.json the flags (so --resume rebuilds the same kernel), and the report marks
    it. Fails if the exploration ran past the run (no retained draws) or the phase was lost."""
    out = tmp_path / "run"
    args = ["run", "cliff", "--chains", "2", "--steps", "40", "--num-episodes", "2", "--curiosity-weight", "3",
            "--no-progress", "--no-compare", "--out", str(out)]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "explored with its curiosity term for the first 10 steps" in printed
    idata = diagnostics.load(out / "samples.nc")
    assert idata.warmup_posterior.sizes["draw"] == 10 and idata.posterior.sizes["draw"] == 30
    assert json.loads(idata.posterior.attrs["hyperparameters"])["curiosity_weight"] == 3.0
    saved = json.loads((out / "run.json").read_text())  # --resume derives the same phase from them
    assert saved["steps"] == 40 and "explore_steps" in saved and saved["curiosity_weight"] == 3.0
    html = (out / "report.html").read_text()
    assert "exploration phase" in html


@pytest.mark.parametrize("extra,match", [
    (["--explore-steps", "-1"], "explore_steps must be"),
    (["--curiosity", "counts", "--aggregation", "sum"], "--aggregation is the paper's"),
    (["--kernel", "pm", "--curiosity", "rnd"], "--curiosity is not an option of --kernel pm"),
    (["--explore-steps", "5", "--anneal-steps", "9"], "anneal_steps must be"),
])
def test_novelty_flags_bad_input_is_one_line(tmp_path, capsys, extra, match):
    assert main(["run", "cliff", "--chains", "2", "--steps", "4", "--no-progress", "--no-compare",
                 "--out", str(tmp_path / "r"), *extra]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1
    assert not (tmp_path / "r" / "samples.nc").exists()
