import json

import numpy as np
import pytest

from cameo_mcmc import diagnostics as dg


def test_groups_variables_and_round_trip(grid_run, tmp_path):
    model, result = grid_run
    idata = dg.to_inference_data(result, model, seed=0)
    post, stats = idata.posterior, idata.sample_stats
    assert post["theta"].dims == ("chain", "draw", "param")
    assert list(post["param"].values[:2]) == ["W1[0,0]", "W1[0,1]"]
    for name in ("mean_return", "log_utility", "curiosity_error", "mean_length",
                 "eval_mean_return", "eval_solved"):
        assert post[name].shape == (3, 120), name
    for name in ("acceptance_rate", "is_accepted", "log_prior", "bootstrap_ess", "env_steps",
                 "proposal_mean_return", "curiosity_loss"):
        assert stats[name].shape == (3, 120), name
    # The per-draw return is the current point's after the step: it follows acceptances.
    acc = stats["is_accepted"].values
    prop = stats["proposal_mean_return"].values
    np.testing.assert_array_equal(post["mean_return"].values[acc], prop[acc])
    attrs = post.attrs
    assert attrs["model"] == "gridworld" and attrs["kernel"] == "cameo-paper" and attrs["seed"] == 0
    hyper = json.loads(attrs["hyperparameters"])
    assert hyper["mu"] == 1.0 and hyper["curiosity_weight"] == 1.0  # the default preset, recorded
    assert "jax" in json.loads(attrs["package_versions"])
    assert attrs["target_moves"] == 1
    path = dg.save(idata, tmp_path / "run" / "samples.nc")
    back = dg.load(path)
    for group in ("posterior", "sample_stats"):
        for name, da in idata[group].data_vars.items():
            np.testing.assert_array_equal(back[group][name].values, da.values)
        assert dict(back[group].attrs).keys() >= {"model", "kernel", "hyperparameters"}


def test_mcwm_log_prior_tracks_the_chain(cliff_mcwm_run):
    model, result = cliff_mcwm_run
    idata = dg.to_inference_data(result, model)
    theta = idata.posterior["theta"].values
    want = np.asarray(model.log_prior(theta))
    np.testing.assert_allclose(idata.sample_stats["log_prior"].values, want, rtol=1e-5, atol=1e-6)
    assert "curiosity_error" not in idata.posterior


def test_failed_save_leaves_the_old_file(grid_run, tmp_path, monkeypatch):
    model, result = grid_run
    idata = dg.to_inference_data(result, model)
    target = tmp_path / "samples.nc"
    target.write_bytes(b"old")

    def boom(self, path, *a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(type(idata), "to_netcdf", boom)
    with pytest.raises(OSError):
        dg.save(idata, target)
    assert target.read_bytes() == b"old" and len(list(tmp_path.iterdir())) == 1


def test_load_errors(tmp_path):
    with pytest.raises(ValueError, match="no samples file"):
        dg.load(tmp_path / "missing.nc")
    bad = tmp_path / "bad.nc"
    bad.write_text("not netcdf")
    with pytest.raises(ValueError, match="not a readable NetCDF"):
        dg.load(bad)
