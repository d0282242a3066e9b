"""Draws on disk segment by segment (``sample(..., draws_to=DrawFolder(...))``): the folder's
InferenceData is the in-memory run's, a resumed run drops what its checkpoint does not count,
and another run's folder is refused."""

import os

import jax
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import diagnostics, models
from cameo_mcmc.sampling import checkpoint as run_checkpoint


def _assert_same_idata(a, b):
    assert sorted(a.groups()) == sorted(b.groups())
    for g in a.groups():
        assert sorted(a[g].data_vars) == sorted(b[g].data_vars), g
        np.testing.assert_array_equal(a[g]["draw"].values, b[g]["draw"].values)
        for v in a[g].data_vars:
            np.testing.assert_array_equal(a[g][v].values, b[g][v].values, err_msg=f"{g}.{v}")
    for k in ("num_steps", "exploration_steps", "adaptation_env_steps", "target_moves", "kernel", "hyperparameters"):
        assert a.posterior.attrs.get(k) == b.posterior.attrs.get(k), k


@pytest.mark.parametrize("explore", [6, None])
def test_folder_holds_the_in_memory_runs_inference_data(tmp_path, explore):
    """Segments of 4 steps with a 6-step exploration (a segment all warmup, one split, one all
    retained) and the always-on schedule (every segment warmup, the whole run the moving
    target's posterior): the folder's InferenceData must equal ``to_inference_data`` of the
    same run in memory. Fails on a segment whose draws restart at 0, a split that puts a
    whole-exploration segment in the posterior, or attrs counted for one segment only."""
    m = models.get("cliff")
    algo = cm.cameo(m, curiosity="counts", curiosity_weight=5.0, explore_steps=explore, num_episodes=3)
    kw = dict(num_chains=4, num_steps=10, progress=False)
    whole = cm.sample(algo, jax.random.key(2), **kw)
    folder = diagnostics.DrawFolder(tmp_path / "draws", m, seed=2, segment_steps=4)
    part = cm.sample(algo, jax.random.key(2), **kw, draws_to=folder)
    assert part.positions is None and part.infos is None
    assert part.metadata["draws_to"] == str(tmp_path / "draws")
    np.testing.assert_array_equal(np.asarray(part.final_state.position), np.asarray(whole.final_state.position))
    assert len([f for f in os.listdir(tmp_path / "draws") if f.endswith(".nc")]) == 3
    disk = diagnostics.load_draws(tmp_path / "draws")
    _assert_same_idata(diagnostics.to_inference_data(whole, m, seed=2), disk)
    if explore is not None:
        assert disk.posterior.attrs["exploration_steps"] == 6


def test_resumed_run_drops_the_segment_its_checkpoint_does_not_count(tmp_path, monkeypatch):
    """A kill between a segment's draw file and its checkpoint leaves a file beyond the
    checkpoint; the resumed run must drop and rewrite it (not keep both, not keep a stale
    one), and the folder then equals an uninterrupted run's draws. A checkpoint written
    with a sink is not resumed by a run that keeps its draws in memory (it would lose the
    first draws)."""
    m = models.get("cliff")
    algo = cm.mcwm(m, num_episodes=3)
    kw = dict(num_chains=2, num_steps=9, progress=False, checkpoint=str(tmp_path / "ck"), checkpoint_every=3)
    real = run_checkpoint.write_run
    calls = []

    def dies_at_the_second(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt  # the draw file of steps 3..5 is written, its checkpoint is not
        return real(*a, **k)

    monkeypatch.setattr(run_checkpoint, "write_run", dies_at_the_second)
    with pytest.raises(KeyboardInterrupt):
        cm.sample(algo, jax.random.key(5), **kw, draws_to=diagnostics.DrawFolder(tmp_path / "d", m))
    monkeypatch.setattr(run_checkpoint, "write_run", real)
    assert len([f for f in os.listdir(tmp_path / "d") if f.endswith(".nc")]) == 2
    cm.sample(algo, jax.random.key(5), **kw, draws_to=diagnostics.DrawFolder(tmp_path / "d", m))
    whole = cm.sample(algo, jax.random.key(5), num_chains=2, num_steps=9, progress=False)
    _assert_same_idata(diagnostics.to_inference_data(whole, m), diagnostics.load_draws(tmp_path / "d"))
    with pytest.raises(ValueError, match="draws went to a sink"):
        cm.sample(algo, jax.random.key(5), **kw)


def test_another_runs_folder_is_refused_and_left_intact(tmp_path):
    """A folder of one run's draws given to a run with another key: a one-line ValueError,
    and the files are untouched (a sink that deleted them would lose a user's run)."""
    m = models.get("cliff")
    algo = cm.mcwm(m, num_episodes=2)
    kw = dict(num_chains=2, num_steps=4, progress=False)
    cm.sample(algo, jax.random.key(0), **kw, draws_to=diagnostics.DrawFolder(tmp_path, m, segment_steps=2))
    before = sorted(os.listdir(tmp_path))
    with pytest.raises(ValueError, match="another run"):
        cm.sample(algo, jax.random.key(1), **kw, draws_to=diagnostics.DrawFolder(tmp_path, m, segment_steps=2))
    assert sorted(os.listdir(tmp_path)) == before
    with pytest.raises(ValueError, match="draws_to must be a draw sink"):
        cm.sample(algo, jax.random.key(0), **kw, draws_to=str(tmp_path))
