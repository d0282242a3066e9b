"""Checkpoints: resuming is bitwise the uninterrupted run, a kill -9 loses at most one
interval and never corrupts the last checkpoint, bad files are refused and left intact."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import jax
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc.sampling import checkpoint as ckpt
from cameo_mcmc import models
from cameo_mcmc.sampling import checkpoint as run_checkpoint


def _leaves(result):
    return jax.tree.leaves((result.positions, result.infos, result.evaluations, result.final_state))


def _assert_bitwise(a, b):
    la, lb = _leaves(a), _leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


# Slow: a minute of compiling segmented CAMEO programs; the default suite resumes bitwise in
# test_kill_9_mid_run_then_resume (pm). Run with -m slow after touching the kernel states.
@pytest.mark.slow
@pytest.mark.parametrize("kernel", ["cameo", "pm", "de"])
def test_resume_after_a_crash_is_bitwise_the_uninterrupted_run(kernel, tmp_path, monkeypatch):
    """A run that dies after its first checkpoint, resumed, gives bitwise the positions,
    infos, evaluations and final state (Phi, optimiser, normaliser, stored episodes) of the
    uninterrupted run: fails if the step keys restart at 0 on resume, if part of the kernel
    state (e.g. Adam's moments) is not saved, or if the draws so far are lost."""
    model = models.get("gridworld")
    algo = model.algorithm(kernel, num_episodes=3)
    kw = dict(num_chains=4 if kernel == "de" else 2, num_steps=13, progress=False, evaluation_episodes=2)
    whole = cm.sample(algo, jax.random.key(4), **kw)

    real = run_checkpoint.write_run
    calls = []

    def crash_after_first(*args, **kwargs):
        real(*args, **kwargs)
        calls.append(1)
        raise KeyboardInterrupt  # the process dies right after its first checkpoint

    monkeypatch.setattr(run_checkpoint, "write_run", crash_after_first)
    with pytest.raises(KeyboardInterrupt):
        cm.sample(algo, jax.random.key(4), checkpoint=str(tmp_path), checkpoint_every=5, **kw)
    monkeypatch.setattr(run_checkpoint, "write_run", real)
    meta, _ = ckpt.load(tmp_path)
    assert meta["step"] == 5 and calls == [1]
    resumed = cm.sample(algo, jax.random.key(4), checkpoint=str(tmp_path), checkpoint_every=5, **kw)
    _assert_bitwise(whole, resumed)
    assert ckpt.load(tmp_path)[0]["step"] == 13


SCRIPT = textwrap.dedent("""
    import sys, jax, cameo_mcmc as cm
    from cameo_mcmc import models
    algo = models.get("cliff").algorithm("pm", num_episodes=2)
    cm.sample(algo, jax.random.key(9), num_chains=2, num_steps=int(sys.argv[2]), progress=False,
              checkpoint=sys.argv[1], checkpoint_every=int(sys.argv[3]))
""")


def test_kill_9_mid_run_then_resume(tmp_path):
    """A subprocess killed with SIGKILL at a random moment after its first checkpoint: the
    checkpoint on disk is whole (atomic rename), and resuming from it here gives bitwise the
    uninterrupted run."""
    steps, every = 1500, 25
    folder = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(folder), str(steps), str(every)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while not ckpt.exists(folder) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(float(np.random.default_rng().uniform(0.0, 0.5)))
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert ckpt.exists(folder), proc.stderr.read().decode()[-2000:]
    meta, _ = ckpt.load(folder)  # whole, not truncated
    assert 0 < meta["step"] <= steps and meta["step"] % every == 0 or meta["step"] == steps
    leftovers = [f for f in os.listdir(folder) if f != ckpt.FILENAME]
    assert all(f.startswith(".tmp-checkpoint-") for f in leftovers)

    algo = models.get("cliff").algorithm("pm", num_episodes=2)
    kw = dict(num_chains=2, num_steps=steps, progress=False)
    resumed = cm.sample(algo, jax.random.key(9), checkpoint=str(folder), checkpoint_every=every, **kw)
    whole = cm.sample(algo, jax.random.key(9), **kw)
    _assert_bitwise(whole, resumed)


def test_truncated_or_foreign_checkpoints_are_refused_and_left_intact(tmp_path):
    """A truncated file and a checkpoint of another run (other seed) are one-line
    ValueErrors, and the file on disk is not modified."""
    algo = models.get("cliff").algorithm("pm", num_episodes=2)
    kw = dict(num_chains=2, num_steps=4, progress=False, checkpoint_every=2)
    cm.sample(algo, jax.random.key(0), checkpoint=str(tmp_path), **kw)
    path = ckpt.path_of(tmp_path)
    good = open(path, "rb").read()
    with pytest.raises(ValueError, match="another run"):
        cm.sample(algo, jax.random.key(1), checkpoint=str(tmp_path), **kw)
    assert open(path, "rb").read() == good
    with open(path, "wb") as f:
        f.write(good[: len(good) // 2])
    with pytest.raises(ValueError, match="not a readable cameo-mcmc checkpoint"):
        cm.sample(algo, jax.random.key(0), checkpoint=str(tmp_path), **kw)
    assert open(path, "rb").read() == good[: len(good) // 2]
    with pytest.raises(ValueError, match="go together"):
        cm.sample(algo, jax.random.key(0), num_chains=1, num_steps=2, progress=False, checkpoint=str(tmp_path))


@pytest.mark.slow
def test_cli_checkpoint_then_resume(tmp_path, capsys):
    """``run --checkpoint-every K`` writes run.json and checkpoint.npz; ``run --resume DIR``
    finishes the run with its own arguments and writes the samples and the report."""
    from cameo_mcmc.cli import main

    out = tmp_path / "run"
    args = ["run", "cliff", "--kernel", "pm", "--chains", "2", "--steps", "6", "--num-episodes", "2",
            "--no-progress", "--no-compare", "--checkpoint-every", "3", "--out", str(out)]
    assert main(args) == 0
    assert (out / "run.json").exists() and (out / "checkpoint.npz").exists()
    before = (out / "samples.nc").read_bytes()
    (out / "samples.nc").unlink()
    assert main(["run", "--resume", str(out), "--no-progress"]) == 0
    assert (out / "samples.nc").exists() and (out / "report.html").exists()
    import arviz as az

    assert az.from_netcdf(out / "samples.nc").posterior.sizes["draw"] == 6 and len(before) > 0
    assert main(["run", "--resume", str(tmp_path / "nothing"), "--no-progress"]) == 2
    assert "no readable run.json" in capsys.readouterr().err
