"""Property-based tests of the command line (hypothesis): any combination of the flags, valid
or not, ends in a success or in one line on stderr and exit status 2, never a traceback.
Bounded examples here; more with ``-m slow``."""

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cameo_mcmc.cli import main
from cameo_mcmc.kernels.specs import KERNELS

NUMBERS = st.one_of(
    st.integers(-3, 4).map(str),
    st.sampled_from(["0", "0.5", "1", "1e9", "-1e-3", "nan", "inf", "-inf", "x", ""]),
    st.floats(-5, 5, allow_nan=False).map(lambda v: f"{v:.3g}"),
)
FLAGS = {
    "--sigma": NUMBERS, "--temperature": NUMBERS, "--num-episodes": NUMBERS, "--gamma": NUMBERS,
    "--mu": NUMBERS, "--curiosity-weight": NUMBERS, "--correlation": NUMBERS, "--freeze-after": NUMBERS,
    "--levels": st.sampled_from(["0", "1", "2", "3", "-1", "x"]), "--adapt-rounds": st.sampled_from(["0", "1", "x"]),
    "--evaluation": st.sampled_from(["rollout", "bootstrap", "td", "mc"]),
    "--aggregation": st.sampled_from(["mean", "sum", "standardised", "max"]),
    "--prior": st.sampled_from(["box", "box:3", "normal:1", "flat", "box:0", "wide", "normal:-1"]),
    "--pit": st.sampled_from(["terminal", "restart", "lava"]),
    "--utility": st.sampled_from(["mean-exp", "exp-mean", "mean"]),
    "--preset": st.sampled_from(["default", "paper", "best"]),
    "--reference": st.sampled_from(["normal:1", "none", "flat"]),
    "--seed": st.sampled_from(["0", "7", "-1", "x"]),
}


@st.composite
def run_argv(draw, models=("cliff", "gridworld")):
    argv = ["run", draw(st.sampled_from(models + ("pong",))), "--no-compare", "--no-progress",
            "--chains", draw(st.sampled_from(["1", "2", "0"])), "--steps", draw(st.sampled_from(["1", "2", "0"])),
            "--kernel", draw(st.sampled_from(KERNELS + ("hmc",)))]
    for flag in draw(st.lists(st.sampled_from(sorted(FLAGS)), max_size=4, unique=True)):
        argv += [flag, draw(FLAGS[flag])]
    if "--num-episodes" not in argv:
        argv += ["--num-episodes", "2"]
    if "--levels" not in argv and "pt-" in argv[argv.index("--kernel") + 1]:
        argv += ["--levels", "2", "--adapt-rounds", "1"]
    return argv


def check_run(argv, tmp_path, capsys) -> None:
    """The property: exit 0 with the samples written, or exit 2 with one line and nothing written."""
    out = tmp_path / f"run-{abs(hash(tuple(argv)))}"
    capsys.readouterr()  # one example's output only (the fixture is shared by the examples)
    rc = main(argv + ["--out", str(out)])
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    if rc == 0:
        assert (out / "samples.nc").exists() and "warning" not in err, err
    else:
        assert rc == 2, (rc, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "error" in lines[0], err
        assert not (out / "samples.nc").exists()


FUZZ = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture],
                derandomize=True)


@FUZZ
@given(argv=run_argv())
def test_run_flags(argv, tmp_path, capsys):
    check_run(argv, tmp_path, capsys)


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(argv=run_argv(models=("cliff", "gridworld", "cartpole", "acrobot")))
def test_run_flags_many(argv, tmp_path, capsys):
    check_run(argv, tmp_path, capsys)


@FUZZ
@given(argv=st.lists(st.sampled_from(["run", "report", "export", "--out", "--chains", "-1", "pong", "--budget",
                                      "0", "--episodes", "x", "--kernel", "--resume", "/nonexistent",
                                      "--help-me"]), min_size=1, max_size=5))
def test_any_words(argv, capsys):
    """Arbitrary words (none that would start a long job): argparse's own errors are one line
    too (its usage block is not printed)."""
    capsys.readouterr()
    rc = main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert rc in (0, 2), rc
    if rc == 2:
        assert len(err.strip().splitlines()) == 1, err
