"""A run's draws on disk, segment by segment: memory stays flat however long the run.

``sample(..., draws_to=DrawFolder(path, model))`` runs its chains in segments and hands each
segment's draws to the folder as the segment ends (before its checkpoint, when there is one);
the host keeps none of them. Each segment is one ArviZ NetCDF file,
``path/draws-<first>-<end>.nc``, the segment's ``to_inference_data`` with the run's draw
coordinates, written atomically (a temporary file, then a rename): a ``kill -9`` leaves every
file whole, and ArviZ reads any of them while the run goes on. ``load_draws(path)`` joins them
along ``draw`` into the InferenceData ``to_inference_data`` gives for the whole run in memory
(tests/diagnostics/test_draws_on_disk.py).

Why files per segment and not one growing file: a NetCDF4 (HDF5) file appended in place can be
left unreadable by a kill during the append; a rename cannot. Zarr stores append in place but
ArviZ 0.23 reads only Zarr 2, which is not installed with it.
"""

from __future__ import annotations

import json
import os
import re
import time

import arviz as az
import numpy as np
import xarray as xr

from cameo_mcmc.files import atomic_write, jsonable
from cameo_mcmc.kernels.hyperparameters import count
from cameo_mcmc.sampling.result import SampleResult

from .inference_data import save, to_inference_data

__all__ = ["DrawFolder", "load_draws"]

RUN_FILE = "run.json"
_PART = re.compile(r"^draws-(\d{10})-(\d{10})\.nc$")


def _parts(path: str) -> list[tuple[int, int, str]]:
    """(first draw, end, file) of every segment file in ``path``, in draw order."""
    out = []
    for name in os.listdir(path) if os.path.isdir(path) else ():
        m = _PART.match(name)
        if m:
            out.append((int(m.group(1)), int(m.group(2)), os.path.join(path, name)))
    return sorted(out)


class DrawFolder:
    """A draw sink for ``sample(..., draws_to=)``: one ArviZ NetCDF file per segment in ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        The folder (made if missing). It belongs to one run: a folder holding another run's
        draws is refused, one holding this run's is continued from its checkpoint's step.
    model : Model, optional
        Names the parameters and fills the attrs, as in ``to_inference_data``.
    seed : int, optional
        Recorded in the attrs.
    segment_steps : int
        Steps per segment when ``sample`` has no ``checkpoint_every`` (which then sets them).
    """

    def __init__(self, path: str | os.PathLike, model=None, *, seed: int | None = None, segment_steps: int = 1000):
        self.path = os.fspath(path)
        self.model, self.seed = model, seed
        self.segment_steps = count("segment_steps", segment_steps)
        self._clock = time.perf_counter()

    def resume(self, done: int, identity: dict) -> None:
        """Make the folder this run's with its first ``done`` draws: refuse another run's
        folder, and drop the segments from ``done`` on (written before a checkpoint that a
        kill kept from being written)."""
        if os.path.exists(self.path) and not os.path.isdir(self.path):
            raise ValueError(f"draws_to's path must be a folder, {self.path} is a file")
        os.makedirs(self.path, exist_ok=True)
        ident = json.loads(json.dumps(jsonable(identity), sort_keys=True))
        run_file = os.path.join(self.path, RUN_FILE)
        parts = _parts(self.path)
        if os.path.isfile(run_file):
            with open(run_file) as f:
                saved = json.load(f)
            if saved != ident:
                diff = sorted(k for k in set(saved) | set(ident) if saved.get(k) != ident.get(k))
                raise ValueError(f"{self.path} holds the draws of another run (its {', '.join(diff)} differ); "
                                 f"it was left untouched: use another folder or the same arguments")
        elif parts:
            raise ValueError(f"{self.path} holds draw files but no {RUN_FILE}: not a folder of this run's; "
                             f"it was left untouched")
        else:
            atomic_write(run_file, lambda tmp: _write_json(tmp, ident), ".json")
        kept = 0
        for first, end, file in parts:
            if first >= done:
                os.remove(file)
            elif first == kept and end <= done:
                kept = end
        if kept != done:
            raise ValueError(f"{self.path} has the draws 0..{kept - 1} but its run's checkpoint counts {done}: "
                             f"a draw file is missing; start the run in a new folder")
        self._clock = time.perf_counter()

    def write(self, start: int, positions, infos, evaluations, metadata: dict) -> str:
        """Write the draws ``start .. start + K - 1`` of one segment (``[chain, K, ...]``)."""
        now = time.perf_counter()
        meta = {**(metadata or {}), "wall_time_s": now - self._clock}
        self._clock = now
        seg = SampleResult(positions, infos, None, None, evaluations, meta)
        idata = to_inference_data(seg, self.model, seed=self.seed, first_draw=int(start), segment=True)
        end = int(start) + int(np.shape(positions)[1])
        return save(idata, os.path.join(self.path, f"draws-{int(start):010d}-{end:010d}.nc"))


def _write_json(path: str, obj) -> None:
    with open(path, "w") as f:
        json.dump(obj, f, sort_keys=True, indent=1)


def load_draws(path: str | os.PathLike) -> az.InferenceData:
    """The draws a ``DrawFolder`` holds, joined along ``draw``: the InferenceData
    ``to_inference_data`` gives for the same run kept in memory (warmup groups for the
    exploration phase, its length in ``attrs["exploration_steps"]``).

    Parameters
    ----------
    path : str or os.PathLike
        The folder given to ``DrawFolder``; it may belong to a run still going on.

    Returns
    -------
    arviz.InferenceData
    """
    path = os.fspath(path)
    parts = _parts(path)
    if not parts:
        raise ValueError(f"no draw files (draws-*.nc) in {path}")
    idatas = [az.from_netcdf(file) for _, _, file in parts]
    names = [g for g in ("posterior", "sample_stats", "warmup_posterior", "warmup_sample_stats")
             if any(g in i.groups() for i in idatas)]
    groups = {g: xr.concat([i[g] for i in idatas if g in i.groups()], dim="draw", combine_attrs="override")
              for g in names}
    attrs = dict(next(i[g] for i in reversed(idatas) for g in ("posterior", "warmup_posterior")
                      if g in i.groups()).attrs)
    warm_env = sum(int(i.warmup_sample_stats["env_steps"].values.sum()) for i in idatas
                   if "warmup_sample_stats" in i.groups() and "env_steps" in i.warmup_sample_stats)
    first = idatas[0]["posterior" if "posterior" in idatas[0].groups() else "warmup_posterior"].attrs
    first_warm = (int(idatas[0].warmup_sample_stats["env_steps"].values.sum())
                  if "warmup_sample_stats" in idatas[0].groups() and "env_steps" in idatas[0].warmup_sample_stats else 0)
    base_adaptation = int(first.get("adaptation_env_steps", 0)) - first_warm  # what a warmup spent before the run
    attrs.update(num_steps=int(parts[-1][1]), wall_time_s=float(sum(
        float(i[g].attrs.get("wall_time_s", np.nan)) for i in idatas
        for g in (("posterior",) if "posterior" in i.groups() else ("warmup_posterior",)))))
    attrs.pop("exploration_steps", None)
    attrs.pop("adaptation_env_steps", None)
    if "posterior" not in groups:  # the curiosity weight never reached 0: the moving target's draws
        groups = {"posterior": groups.pop("warmup_posterior"), "sample_stats": groups.pop("warmup_sample_stats")}
        attrs["target_moves"] = 1
    elif "warmup_posterior" in groups:
        attrs["exploration_steps"] = int(groups["warmup_posterior"].sizes["draw"])
        attrs["adaptation_env_steps"] = base_adaptation + warm_env
        attrs["target_moves"] = 0
    elif base_adaptation:
        attrs["adaptation_env_steps"] = base_adaptation
    for g in ("posterior", "sample_stats"):
        groups[g].attrs = dict(attrs)
    return az.InferenceData(**groups)
