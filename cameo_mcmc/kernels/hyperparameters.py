"""Validation of kernel hyperparameters: clear errors before anything is traced."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..envs.base import is_concrete


def number(name: str, value: Any, what: str = "a number") -> float:
    """``value`` as a float; a bool, a string, a sequence or None is a ValueError naming ``name``."""
    if isinstance(value, (bool, str)) or np.ndim(value) != 0:
        raise ValueError(f"{name} must be {what}, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {value!r}") from None


def positive(name: str, value: Any) -> float:
    v = number(name, value, "a number > 0")
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"{name} must be > 0 (and finite), got {value!r}")
    return v


def count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def discount(name: str, value: Any) -> float:
    v = number(name, value, "a number in (0, 1]")
    if not 0.0 < v <= 1.0:
        raise ValueError(f"{name} must be in (0, 1], got {value!r}")
    return v


def unit_interval(name: str, value: Any) -> float:
    v = number(name, value, "a number in [0, 1]")
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")
    return v


def flag(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def common_resets(value: Any, correlation: Any) -> bool:
    """``common_resets``: a bool, and only with a correlation (it is the correlated kernel's)."""
    v = flag("common_resets", value)
    if v and correlation is None:
        raise ValueError("common_resets is the correlated kernel's: pass correlation= too")
    return v


def choice(name: str, value: Any, options: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} must be one of {options}, got {value!r}")
    return value


def scale(name: str, value: Any):
    """A proposal scale: a number > 0, a vector of positive per-component scales, or a
    square, finite, non-singular scale matrix S (the move S z has covariance S S^T).
    Returns a float or a float64 array; a traced value is returned as it is."""
    if not is_concrete(value):
        return value
    try:
        s = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number > 0 (or a vector or scale matrix), got {value!r}") from None
    if s.ndim > 2:
        raise ValueError(f"{name} must be a scalar, a vector or a matrix, got shape {s.shape}")
    if s.ndim < 2 and not (np.all(np.isfinite(s)) and np.all(s > 0)):
        raise ValueError(f"{name} must be > 0 (and finite), got {value!r}")
    if s.ndim == 2 and (s.shape[0] != s.shape[1] or not np.all(np.isfinite(s))
                        or np.linalg.matrix_rank(s) < s.shape[0]):
        raise ValueError(f"{name} as a matrix is a scale matrix S (moves S z, covariance S S^T): it "
                         f"must be square, finite and non-singular, got shape {s.shape}")
    return float(s) if s.ndim == 0 else s


# hyperparameter -> the kernels that take it, filled in by the kernel specs' table (``kernels.specs``,
# which imports every kernel module, this one included): what an error names as the fix
OWNERS: dict[str, tuple[str, ...]] = {}


def check_known(given, allowed: tuple[str, ...], kernel: str) -> None:
    """A name ``kernel`` does not take is one line: whose it is (``OWNERS``) and what
    ``kernel`` takes."""
    unknown = sorted(set(given) - set(allowed))
    if not unknown:
        return
    owners = lambda k: [o for o in OWNERS.get(k, ()) if o != kernel]  # noqa: E731
    whose = "; ".join(f"{k} is {', '.join(o)}'s" for k in unknown if (o := owners(k)))
    raise ValueError(f"unknown hyperparameter(s) {unknown} for {kernel}" + (f" ({whose})" if whose else "")
                     + f"; {kernel} takes: {sorted(allowed)}")


def merge(defaults: dict, overrides: dict, allowed: tuple[str, ...], kernel: str) -> dict:
    check_known(overrides, allowed, kernel)
    out = {k: defaults.get(k) for k in allowed if k in defaults}
    out.update({k: v for k, v in overrides.items() if v is not None})
    return out


def resolve(model, hyper: dict, allowed: tuple[str, ...], kernel: str) -> dict:
    """The model's defaults overridden by ``hyper`` (only ``allowed`` names), validated:
    what every model kernel shares (sigma, temperature, num_episodes, gamma)."""
    h = merge(model.defaults, hyper, allowed, kernel)
    h["sigma"] = scale("sigma", h["sigma"])
    h["temperature"] = positive("temperature", h["temperature"])
    h["num_episodes"] = count("num_episodes", h["num_episodes"])
    h["gamma"] = discount("gamma", h["gamma"])
    return h


__all__ = ["OWNERS", "check_known", "choice", "common_resets",
           "count", "discount", "flag", "merge", "number", "positive", "resolve", "scale",
           "unit_interval"]
