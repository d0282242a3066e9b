"""Validation of kernel hyperparameters: clear errors before anything is traced."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def positive(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number > 0, got {value!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"{name} must be > 0 (and finite), got {value!r}")
    return v


def count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def discount(name: str, value: Any) -> float:
    v = float(value)
    if not 0.0 < v <= 1.0:
        raise ValueError(f"{name} must be in (0, 1], got {value!r}")
    return v


def unit_interval(name: str, value: Any) -> float:
    v = float(value)
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")
    return v


def scale(name: str, value: Any):
    """A proposal scale: a number > 0, a vector of them, or a scale matrix S (covariance
    S S^T; checked by ``pseudo_marginal.check_sigma``)."""
    if np.ndim(value) == 0:
        return positive(name, value)
    arr = np.asarray(value, np.float64)
    if not (np.all(np.isfinite(arr)) and (arr.ndim == 2 or np.all(arr > 0))):
        raise ValueError(f"{name} must be > 0 (scalar or per-component vector), got {value!r}")
    return arr


def merge(defaults: dict, overrides: dict, allowed: tuple[str, ...], kernel: str) -> dict:
    unknown = sorted(set(overrides) - set(allowed))
    if unknown:
        raise ValueError(f"unknown hyperparameter(s) {unknown} for {kernel}; allowed: {sorted(allowed)}")
    out = {k: defaults.get(k) for k in allowed if k in defaults}
    out.update({k: v for k, v in overrides.items() if v is not None})
    return out
