"""PRNG keys: both kinds accepted, and named independent streams.

``jax.random.fold_in(key, d)`` equals ``jax.random.split(key, n)[d]`` (threefry, partitionable
splits), so folding in small integers next to a split reuses keys: the estimator key of
``fold_in(key, 1)`` was the acceptance key ``split(key, 2)[1]``. ``stream(key, name)`` folds in
the CRC-32 of a name instead, far beyond any split count used here.
"""

from __future__ import annotations

import zlib
from typing import Any

import jax
import jax.numpy as jnp

Array = jax.Array


def as_key(key: Any, name: str = "rng_key") -> Array:
    """A typed PRNG key array from a typed key (``jax.random.key``) or a raw uint32 key
    (``jax.random.PRNGKey``, trailing axis of the key data): ``wrap_key_data`` of the raw
    key, so both kinds give identical draws. Anything else is a ``ValueError``."""
    if isinstance(key, jax.Array) and jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key):
        return key
    arr = jnp.asarray(key) if not isinstance(key, jax.Array) else key
    if arr.dtype == jnp.uint32 and arr.ndim >= 1:
        try:
            return jax.random.wrap_key_data(arr)
        except (TypeError, ValueError):
            pass
    raise ValueError(f"{name} must be a jax.random.key or a raw jax.random.PRNGKey, got dtype "
                     f"{arr.dtype} and shape {tuple(arr.shape)}")


def stream(key: Array, name: str) -> Array:
    """An independent key for the named purpose (``"estimate"``, ``"train"``, ...)."""
    return jax.random.fold_in(key, zlib.crc32(name.encode()) & 0x7FFFFFFF)
