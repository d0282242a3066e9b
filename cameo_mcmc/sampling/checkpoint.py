"""Checkpoints of a ``sample`` run: the chains' full kernel state, the step index, the key
and the draws so far, in one ``.npz`` file (NumPy arrays only, read with
``allow_pickle=False``: no pickle), written atomically (a temporary file in the same folder,
fsync, rename; then the folder is fsynced), so a ``kill -9`` at any moment leaves the last
good checkpoint whole.

Why not orbax-checkpoint: it would add tensorstore and a dozen other packages to the install
for what is here a flat list of arrays; the state's structure is not stored but rebuilt from
the algorithm (``jax.eval_shape`` of its ``init``), and the file's leaves must match it in
number, shape and dtype, so a foreign or stale file is refused instead of misread.
"""

from __future__ import annotations

import json
import os
import zipfile
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..files import atomic_write
from ..kernels.base import step_all
from .result import Evaluation

FORMAT = "cameo-mcmc-checkpoint/1"
FILENAME = "checkpoint.npz"


def _host(leaf) -> np.ndarray:
    leaf = jnp.asarray(leaf) if not isinstance(leaf, jax.Array) else leaf
    if jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key):
        return np.asarray(jax.random.key_data(leaf))
    return np.asarray(leaf)


def path_of(folder: str | os.PathLike) -> str:
    return os.path.join(os.fspath(folder), FILENAME)


def save(folder: str | os.PathLike, meta: dict, trees: dict[str, Any]) -> str:
    """Write ``trees`` (name -> pytree of arrays) and ``meta`` (JSON) atomically and durably
    (``files.atomic_write``)."""
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    arrays = {"meta": np.array(json.dumps({"format": FORMAT, **meta}, sort_keys=True))}
    for name, tree in trees.items():
        leaves = jax.tree.leaves(tree)
        arrays[f"{name}/count"] = np.array(len(leaves))
        for i, leaf in enumerate(leaves):
            arrays[f"{name}/{i}"] = _host(leaf)
    atomic_write(path_of(folder), lambda tmp: np.savez(tmp, **arrays), ".npz", durable=True)
    return path_of(folder)


def exists(folder: str | os.PathLike) -> bool:
    return os.path.isfile(path_of(folder))


def load(folder: str | os.PathLike) -> tuple[dict, dict[str, list[np.ndarray]]]:
    """(meta, name -> list of leaves); a one-line ``ValueError`` for a truncated, corrupt or
    foreign file (which is left as it is)."""
    path = path_of(folder)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta.get("format") != FORMAT:
                raise ValueError("format")
            out: dict[str, list[np.ndarray]] = {}
            for key in z.files:
                if key.endswith("/count"):
                    name = key[: -len("/count")]
                    out[name] = [z[f"{name}/{i}"] for i in range(int(z[key]))]
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError, EOFError) as e:
        raise ValueError(f"{path} is not a readable cameo-mcmc checkpoint ({type(e).__name__}: {e}); "
                         f"it was left untouched") from None
    return meta, out


def restore(template: Any, leaves: list[np.ndarray], what: str) -> Any:
    """Put saved leaves into ``template``'s structure (shapes and dtypes must match)."""
    t_leaves, treedef = jax.tree.flatten(template)
    if len(t_leaves) != len(leaves):
        raise ValueError(f"checkpoint's {what} has {len(leaves)} arrays, this run's has {len(t_leaves)}: "
                         f"not a checkpoint of this kernel")
    out = []
    for t, x in zip(t_leaves, leaves):
        is_key = jax.dtypes.issubdtype(t.dtype, jax.dtypes.prng_key)
        key_shape = np.shape(jax.random.key_data(jax.random.key(0))) if is_key else ()
        want_shape = tuple(t.shape) + tuple(key_shape)
        if tuple(x.shape) != want_shape or (not is_key and np.dtype(x.dtype) != np.dtype(t.dtype)):
            raise ValueError(f"checkpoint's {what} does not match this run (an array of shape {x.shape} "
                             f"{x.dtype} where {tuple(t.shape)} {t.dtype} is expected)")
        out.append(jax.random.wrap_key_data(jnp.asarray(x)) if is_key else jnp.asarray(x))
    return jax.tree.unflatten(treedef, out)


# --- a sample() run's checkpoint: its identity, state and draws ---------------------------------


def run_identity(algorithm, rng_key, num_chains: int, num_steps: int, evaluation_episodes: int) -> dict:
    """What makes a checkpoint this run's: the kernel, its hyperparameters, the sizes, the key."""
    return {"kernel": getattr(algorithm, "kernel_name", "custom"),
            "hyperparameters": json.dumps(dict(getattr(algorithm, "hyperparameters", {})), sort_keys=True, default=repr),
            "num_chains": num_chains, "num_steps": num_steps, "evaluation_episodes": evaluation_episodes,
            "rng_key": np.asarray(jax.random.key_data(rng_key)).ravel().tolist()}


def write_run(folder, identity: dict, done: int, states, parts, initial_positions) -> None:
    """The state after ``done`` steps and the draws so far (``parts``: per segment
    ``(positions, infos, evaluations)``; none when they went to a sink)."""
    cat = lambda *xs: np.concatenate([np.asarray(x) for x in xs], axis=1)  # noqa: E731
    draws = {}
    if parts:
        draws = {"positions": cat(*[p[0] for p in parts]), "infos": jax.tree.map(cat, *[p[1] for p in parts])}
    if parts and parts[0][2] is not None:
        draws["evaluations"] = jax.tree.map(cat, *[p[2] for p in parts])
    save(folder, {**identity, "step": done}, {"state": states, "initial_positions": initial_positions, **draws})


def resume_run(folder, algorithm, identity: dict, rng_key, num_chains: int, initial_positions, k_init,
               initial_state):
    """(state, steps done, draws so far, initial positions) from ``folder``'s checkpoint, or
    a fresh start when there is none; a checkpoint of another run is a ``ValueError``.
    ``rng_key`` is any key of the run's key type (it only shapes the info template)."""
    if not exists(folder):
        return initial_state, 0, [], initial_positions
    meta, saved = load(folder)
    diff = [k for k in identity if meta.get(k) != identity[k]]
    if diff:
        raise ValueError(f"{path_of(folder)} is a checkpoint of another run (its {', '.join(diff)} "
                         f"differ); it was left untouched: use another folder or the same arguments")
    init_shape = jax.eval_shape(jax.vmap(algorithm.init), initial_positions,
                                jax.random.split(k_init, num_chains))
    state = restore(init_shape if initial_state is None else initial_state, saved["state"], "state")
    positions0 = restore(initial_positions, saved["initial_positions"], "initial positions")
    done = int(meta["step"])
    if "positions" not in saved:  # the draws went to a sink
        if not identity.get("draws_to_sink"):
            raise ValueError(f"{path_of(folder)} is a checkpoint of a run whose draws went to a sink (draws_to=); "
                             f"resume it with the same draws_to, or use another folder")
        return state, done, [], positions0
    # The draws so far, shaped like one segment's output (the info's structure from the kernel).
    info_shape = jax.eval_shape(lambda k, s: step_all(algorithm, jax.random.split(k, num_chains), s)[1],
                                rng_key, init_shape)
    info_template = jax.tree.map(lambda x: jax.ShapeDtypeStruct((num_chains, done) + x.shape[1:], x.dtype),
                                 info_shape)
    infos = restore(info_template, saved["infos"], "draws")
    positions = jnp.asarray(saved["positions"][0])
    evals = None
    if "evaluations" in saved:
        evals = Evaluation(*[jnp.asarray(x) for x in saved["evaluations"]])
    return state, done, [(positions, infos, evals)], positions0
