"""The chain axis over devices: a 1-D mesh, each device its share of the chains, chain c
with the same keys on any number of devices; multi-process runs through ``jax.distributed``."""

from __future__ import annotations

from typing import Any

import jax
import numpy as np
from jax.experimental import multihost_utils

CHAINS = "chains"  # the mesh axis the chains are sharded over


def chain_devices(devices: Any, num_chains: int, per_device_multiple: int = 1) -> list:
    """The devices the chains run on: ``devices`` (None: ``jax.devices()``, every device of the
    run, all processes' under ``jax.distributed``), cut to the largest count d such that each
    device runs the same number of chains, a multiple of ``per_device_multiple``."""
    devs = list(jax.devices() if devices is None else devices)
    if not devs:
        raise ValueError("devices must name at least one device")
    n = max(d for d in range(1, len(devs) + 1) if num_chains % (d * per_device_multiple) == 0)
    return devs[:n]


def chain_keys(key, num_chains: int, sharded: bool):
    """``split(key, num_chains)``, or this device's slice of it inside the sharded program:
    chain c gets the same key on any number of devices."""
    keys = jax.random.split(key, num_chains)
    if not sharded:
        return keys
    local = num_chains // jax.lax.axis_size(CHAINS)
    return jax.lax.dynamic_slice_in_dim(keys, jax.lax.axis_index(CHAINS) * local, local)


def to_global(x, mesh, chain_axis: bool):
    """A host value as a global array: the chain axis split over the mesh, or replicated
    (every process computed the same value from the same key)."""
    if isinstance(x, jax.Array) and not x.is_fully_addressable:
        return x
    x = np.asarray(x)
    spec = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(CHAINS) if chain_axis
                                      else jax.sharding.PartitionSpec())
    return jax.make_array_from_callback(x.shape, spec, lambda idx: x[idx])


def gather(tree):
    """Every process gets the whole of each output (multi-process runs)."""
    if jax.process_count() == 1:
        return tree
    return jax.tree.map(lambda x: multihost_utils.process_allgather(x, tiled=True), tree)
