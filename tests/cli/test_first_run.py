"""The first run of the day on a fresh machine prints the command's own lines only."""

import importlib.util
import os
import subprocess
import sys

import pytest

MODELS = ["cliff"] + (["gymnax:MountainCar-v0"] if importlib.util.find_spec("gymnax") else [])


@pytest.mark.parametrize("model", MODELS)
def test_a_first_run_with_empty_caches_prints_no_warning(tmp_path, model):
    """``cameo-mcmc run cliff --steps 40 --chains 2`` (and a gymnax model, whose imports are
    flax's and gymnax's) with an empty user cache (``XDG_CACHE_HOME``:
    ArviZ shows its refactor banner once a day, stamped there, and matplotlib builds its font
    cache there): stderr holds no warning. Fails on a filter that
    misses the banner's leading newline, as the CLI's did, or any other first-run warning. (JAX's
    compilation cache stays the suite's: an empty one only costs time.)"""
    cache = tmp_path / "cache"
    cache.mkdir()
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "MPLCONFIGDIR": str(tmp_path / "mpl")}
    env.pop("PYTHONWARNINGS", None)
    p = subprocess.run([sys.executable, "-m", "cameo_mcmc.cli", "run", model, "--steps", "40", "--chains", "2",
                        "--no-progress", "--out", str(tmp_path / "run")]
                       + (["--no-compare"] if model != "cliff" else []),  # cliff runs the whole path
                       env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "arviz" in os.listdir(cache)  # ArviZ did stamp its banner there: it was the first run
    assert "warn" not in p.stderr.lower(), p.stderr
    assert (tmp_path / "run" / "samples.nc").exists()
