"""The examples run (small budgets) and do what they say."""

import importlib.util
from pathlib import Path

import numpy as np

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
