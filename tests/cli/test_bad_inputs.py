"""The bad-input sweep: each bad input across the Python API and the CLI is a one-line
error naming the parameter (and, where there is a list, the allowed values), exit status 2
on the CLI, and nothing is written. A case fails on the plausible bug of an input that is
accepted (a chain started from garbage), or rejected deep inside a trace with a message
that names nothing the user passed."""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import diagnostics, models
from cameo_mcmc import tempering as pt
from cameo_mcmc.cli import main

CLIFF = models.get("cliff")
D = CLIFF.policy.num_params
PM = CLIFF.algorithm("pm", num_episodes=2)


def _sample(**kw):
    args = dict(num_chains=2, num_steps=2, progress=False)
    args.update(kw)
    return lambda: cm.sample(args.pop("algorithm", PM), jax.random.key(0), **args)


def _empty(path):
    open(path, "wb").close()
    return path


def _foreign_netcdf(path):
    import xarray as xr

    xr.Dataset({"x": ("a", np.arange(3.0))}).to_netcdf(path)
    return path


API = [
    ("num_chains 0", _sample(num_chains=0), "num_chains"),
    ("num_chains float", _sample(num_chains=1.5), "num_chains"),
    ("num_steps negative", _sample(num_steps=-1), "num_steps"),
    ("initial_positions wrong chains", _sample(initial_positions=jnp.zeros((3, D))), "initial_positions"),
    ("initial_positions NaN", _sample(initial_positions=jnp.full((2, D), jnp.nan)), "initial_positions"),
    ("initial_positions wrong size", _sample(initial_positions=jnp.zeros((2, D + 1))), "theta"),
    ("evaluation_episodes negative", _sample(evaluation_episodes=-1), "evaluation_episodes"),
    ("algorithm not a SamplingAlgorithm", _sample(algorithm=object()), "algorithm"),
    ("checkpoint_every alone", _sample(checkpoint_every=2), "checkpoint"),
    ("rng_key a float", lambda: cm.sample(PM, 3.0, num_chains=1, num_steps=1, progress=False), "rng_key"),
    ("sigma 0", lambda: CLIFF.algorithm("pm", sigma=0.0), "sigma"),
    ("sigma singular matrix", lambda: CLIFF.algorithm("pm", sigma=np.zeros((D, D))), "sigma"),
    ("temperature negative", lambda: CLIFF.algorithm("mcwm", temperature=-1.0), "temperature"),
    ("gamma above 1", lambda: CLIFF.algorithm("mcwm", gamma=1.5), "gamma"),
    ("num_episodes 0", lambda: CLIFF.algorithm("pm", num_episodes=0), "num_episodes"),
    ("mu above 1", lambda: CLIFF.algorithm("cameo", mu=1.5), "mu"),
    ("unknown evaluation", lambda: CLIFF.algorithm("cameo-paper", evaluation="mc"), "evaluation must be one of"),
    ("unknown hyperparameter", lambda: CLIFF.algorithm("pm", temprature=1.0), "unknown hyperparameter"),
    ("unknown kernel", lambda: CLIFF.algorithm("hmc"), "kernel must be one of"),
    ("curiosity learning rate", lambda: CLIFF.algorithm("cameo", curiosity={"learning_rate": -1.0}), "learning_rate"),
    ("curiosity unknown option", lambda: CLIFF.algorithm("cameo", curiosity={"hiden": 3}), "curiosity"),
    ("unknown model", lambda: models.get("pong"), "name must be one of"),
    ("unknown preset", lambda: models.get("cliff", preset="fast"), "preset must be one of"),
    ("bad prior", lambda: models.get("cliff", prior="box:-1"), "prior"),
    ("betas not ending at 1", lambda: pt.tempered(CLIFF, "pm", betas=[0.1, 0.5]), "betas"),
    ("flat prior at beta 0", lambda: pt.tempered(models.get("cliff", prior="flat"), "pm", betas=[0.0, 1.0]),
     "improper"),
    ("num_levels 0", lambda: pt.tempered(CLIFF, "pm", num_levels=0), "num_levels"),
    ("flat reference", lambda: pt.tempered(CLIFF, "pm", reference="flat"), "reference"),
    ("reference_power 0", lambda: pt.tempered(CLIFF, "pm", reference="normal:1", reference_power=0), "reference_power"),
]


@pytest.mark.parametrize("name,call,match", API, ids=[c[0] for c in API])
def test_python_api_bad_input(name, call, match):
    with pytest.raises(ValueError, match=match) as e:
        call()
    assert "\n" not in str(e.value).strip()


def test_load_bad_files(tmp_path):
    """Missing, empty and foreign NetCDF files: ValueErrors naming the file."""
    for path, match in ((tmp_path / "none.nc", "no samples file"),
                        (_empty(tmp_path / "empty.nc"), "not a readable NetCDF"),
                        (_foreign_netcdf(tmp_path / "foreign.nc"), "no cameo-mcmc posterior")):
        with pytest.raises(ValueError, match=match):
            diagnostics.load(path)


RUN = ["run", "cliff", "--no-progress", "--no-compare", "--chains", "1", "--steps", "2"]
CLI = [
    ("unknown model", ["run", "pong"], "unknown model"),
    ("sigma negative", RUN + ["--sigma", "-1"], "sigma"),
    ("chains 0", ["run", "cliff", "--chains", "0"], "--chains"),
    ("steps 0", RUN + ["--steps", "0"], "--steps"),
    ("temperature 0", RUN + ["--temperature", "0"], "temperature"),
    ("gamma 2", RUN + ["--gamma", "2"], "gamma"),
    ("num-episodes 0", RUN + ["--num-episodes", "0"], "num_episodes"),
    ("mu out of range", RUN + ["--kernel", "cameo", "--mu", "2"], "mu"),
    ("CAMEO flag on pm", RUN + ["--kernel", "pm", "--mu", "0.5"],
     "--mu is not an option of --kernel pm (it is an option of --kernel cameo-paper"),
    ("tempering flag on pm", RUN + ["--kernel", "pm", "--levels", "4"],
     "--levels is not an option of --kernel pm (it is an option of --kernel pt-"),
    ("levels 0", RUN + ["--kernel", "pt-pm", "--levels", "0"], "--levels"),
    ("level acceptance on pm", RUN + ["--kernel", "pm", "--level-acceptance", "0.25"],
     "option of --kernel pt-pm, pt-mcwm, pt-cameo"),
    ("level acceptance 1.5", RUN + ["--kernel", "pt-pm", "--level-acceptance", "1.5"], "--level-acceptance"),
    ("pit on cartpole", ["run", "cartpole", "--pit", "restart", "--no-progress"], "grid option"),
    ("bad prior", RUN + ["--prior", "box:0"], "prior"),
    ("negative seed", RUN + ["--seed", "-1"], "--seed"),
    ("checkpoint-every 0", RUN + ["--checkpoint-every", "0"], "--checkpoint-every"),
    ("resume without run.json", ["run", "--resume", "/nonexistent/run"], "run.json"),
    ("report of an empty file", ["report", "EMPTY"], "not a readable NetCDF"),
    ("compare budget 0", ["compare", "cliff", "--budget", "0"], "--budget"),
    ("env-param on a paper task", RUN + ["--env-param", "size=3"], "gymnax:NAME"),
    ("curiosity-bins with rnd", RUN + ["--kernel", "cameo", "--curiosity", "rnd", "--curiosity-bins", "8"],
     "options of --curiosity counts"),
    ("curiosity-bins on pm", RUN + ["--kernel", "pm", "--curiosity-bins", "8"],
     "--curiosity-bins is not an option of --kernel pm (it is an option of --kernel cameo-novelty"),
    ("smc 0 particles", ["run", "pendulum", "--kernel", "smc", "--particles", "0"], "num_particles must be"),
    ("smc ESS share 1.5", ["run", "pendulum", "--target-ess", "1.5"], "target_ess must be in (0, 1)"),
    ("particles on pm", RUN + ["--kernel", "pm", "--particles", "64"],
     "--particles is not an option of --kernel pm (it is an option of --kernel smc"),
    ("curiosity-bins on a grid without bounds", RUN + ["--kernel", "cameo", "--curiosity-bins", "8"],
     "observation box"),
]
try:
    import gymnax  # noqa: F401

    GYM = ["run", "gymnax:MountainCar-v0", "--no-progress", "--no-compare", "--chains", "1", "--steps", "2"]
    CLI += [
        ("env-param without =", GYM + ["--env-param", "size"], "KEY=VALUE"),
        ("env-param unknown", GYM + ["--env-param", "size=3"], "bad parameter for gymnax"),
        ("curiosity-bins too many", GYM + ["--kernel", "cameo", "--curiosity-bins", "2000"], "over 2^20"),
    ]
except ImportError:  # the [gymnax] extra is not installed
    pass


@pytest.mark.parametrize("name,argv,match", CLI, ids=[c[0] for c in CLI])
def test_cli_bad_input(name, argv, match, tmp_path, capsys):
    """One line on stderr, exit 2, no traceback, and no output folder created."""
    out = tmp_path / "out"
    argv = [str(_empty(tmp_path / "empty.nc")) if a == "EMPTY" else a for a in argv]
    if argv[0] == "run" and "--resume" not in argv:
        argv = argv + ["--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_cli_unwritable_output(tmp_path, capsys):
    """An --out that cannot be created (under a file; under a read-only folder when not
    root) is refused before sampling, not after it."""
    f = tmp_path / "file"
    f.write_text("x")
    assert main(RUN + ["--out", str(f / "run")]) == 2
    assert "cannot create or write" in capsys.readouterr().err
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    try:
        if os.access(ro, os.W_OK):
            return  # root writes anywhere: the file case above is the check
        assert main(RUN + ["--out", str(ro / "run")]) == 2
        assert "cannot create or write" in capsys.readouterr().err
    finally:
        os.chmod(ro, 0o700)
