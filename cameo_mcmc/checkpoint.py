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
import tempfile
import zipfile
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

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
    """Write ``trees`` (name -> pytree of arrays) and ``meta`` (JSON) atomically."""
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    arrays = {"meta": np.array(json.dumps({"format": FORMAT, **meta}, sort_keys=True))}
    for name, tree in trees.items():
        leaves = jax.tree.leaves(tree)
        arrays[f"{name}/count"] = np.array(len(leaves))
        for i, leaf in enumerate(leaves):
            arrays[f"{name}/{i}"] = _host(leaf)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-checkpoint-", suffix=".npz", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path_of(folder))
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    dir_fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)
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
