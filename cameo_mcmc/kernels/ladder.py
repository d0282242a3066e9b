"""The temperature ladder of parallel tempering: its checks, a geometric start, and the ladder
of equal swap rates from a preliminary run's rejections (Syed et al. 2021, Sec. 5)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .hyperparameters import number


def check_betas(betas: Any) -> np.ndarray:
    """0 <= beta_1 < ... < beta_K = 1."""
    b = np.asarray(betas, dtype=np.float64).reshape(-1)
    if b.size < 1 or not np.all(np.isfinite(b)) or b[0] < 0 or not np.all(np.diff(b) > 0) \
            or b[-1] != 1.0:
        raise ValueError(f"betas must increase strictly from >= 0 to exactly 1, got {list(b)}")
    return b


def ladder(num_levels: int, min_beta: float = 1e-3) -> np.ndarray:
    """A geometric ladder from ``min_beta`` to 1 (``num_levels = 1``: [1.0]); ``adapt``
    replaces it with one of equal swap rates."""
    if isinstance(num_levels, bool) or not isinstance(num_levels, (int, np.integer)) or num_levels < 1:
        raise ValueError(f"num_levels must be an integer >= 1, got {num_levels!r}")
    if num_levels == 1:
        return np.ones(1)
    if not 0.0 < number("min_beta", min_beta, "a number in (0, 1)") < 1.0:
        raise ValueError(f"min_beta must be in (0, 1), got {min_beta!r}")
    b = np.geomspace(min_beta, 1.0, num_levels)
    b[-1] = 1.0
    return b


def communication_barrier(betas: Any, rejection: Any) -> np.ndarray:
    """Lambda(beta_k) = sum_{j < k} r_j, the cumulative swap rejection (Syed et al. 2021,
    Sec. 5: Lambda(1) is the global communication barrier)."""
    r = np.clip(np.asarray(rejection, np.float64), 0.0, 1.0)
    return np.concatenate([[0.0], np.cumsum(r)])


def equalise(betas: Any, rejection: Any, num_levels: int | None = None) -> np.ndarray:
    """A ladder of ``num_levels`` (default: as many) whose adjacent pairs share Lambda(1)
    equally, from the rejection rates of the pairs of ``betas``: the inverse of the
    piecewise-linear Lambda at evenly spaced barrier values; beta_1 and beta_K kept."""
    b = check_betas(betas)
    K = len(b) if num_levels is None else int(num_levels)
    if len(b) < 2 or K < 2:
        return b if K == len(b) else ladder(K)
    lam = communication_barrier(b, rejection)
    lam = lam + 1e-9 * np.arange(len(lam))  # strictly increasing where a pair never rejects
    new = np.interp(np.linspace(lam[0], lam[-1], K), lam, b)
    new[0], new[-1] = b[0], 1.0
    new = np.maximum.accumulate(new)
    for k in range(1, K):  # keep it strictly increasing
        if new[k] <= new[k - 1]:
            new[k] = np.nextafter(new[k - 1], 2.0)
    new[-1] = 1.0
    return check_betas(new)


__all__ = ["check_betas", "communication_barrier", "equalise", "ladder"]
