"""Side-by-side timing for the benchmarks: every candidate once per round, rounds repeated,
so slow spells of a noisy machine hit all candidates alike; medians returned."""

from __future__ import annotations

import time
from typing import Callable

import jax
import numpy as np


def interleaved(fns: dict[str, Callable[[], object]], reps: int) -> dict[str, float]:
    """Median seconds of each zero-argument function (compiled first, results blocked on)."""
    for f in fns.values():
        jax.block_until_ready(f())
    times = {k: [] for k in fns}
    for _ in range(reps):
        for k, f in fns.items():
            t0 = time.perf_counter()
            jax.block_until_ready(f())
            times[k].append(time.perf_counter() - t0)
    return {k: float(np.median(v)) for k, v in times.items()}
