"""The temperature ladder of parallel tempering: its checks, a geometric start, and the ladder
of equal swap rates from a preliminary run's rejections (Syed et al. 2021, Sec. 5)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .hyperparameters import number

__all__ = ["check_betas", "communication_barrier", "equalise", "ladder"]


def check_betas(betas: Any) -> np.ndarray:
    """A ladder, checked: 0 <= beta_1 < ... < beta_K = 1.

    Parameters
    ----------
    betas : array_like
        The inverse temperatures.

    Returns
    -------
    numpy.ndarray
        float64; anything else is a one-line ``ValueError``.
    """
    b = np.asarray(betas, dtype=np.float64).reshape(-1)
    if b.size < 1 or not np.all(np.isfinite(b)) or b[0] < 0 or not np.all(np.diff(b) > 0) \
            or b[-1] != 1.0:
        raise ValueError(f"betas must increase strictly from >= 0 to exactly 1, got {list(b)}")
    return b


def ladder(num_levels: int, min_beta: float = 1e-3) -> np.ndarray:
    """A geometric ladder from ``min_beta`` to 1 (``equalise`` replaces it with one of equal
    swap rates).

    Parameters
    ----------
    num_levels : int
        K >= 1 (1: [1.0]).
    min_beta : float
        beta_1 in (0, 1).

    Returns
    -------
    numpy.ndarray
    """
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
    """The cumulative swap rejection along the ladder (Syed et al. 2021, Sec. 5).

    Parameters
    ----------
    betas : array_like
        [K] inverse temperatures.
    rejection : array_like
        [K-1] each adjacent pair's rejection rate (clipped to [0, 1]).

    Returns
    -------
    numpy.ndarray
        [K]: Lambda(beta_k) = sum_{j < k} r_j; Lambda(1) is the global communication barrier.
    """
    r = np.clip(np.asarray(rejection, np.float64), 0.0, 1.0)
    return np.concatenate([[0.0], np.cumsum(r)])


def equalise(betas: Any, rejection: Any, num_levels: int | None = None) -> np.ndarray:
    """A ladder whose adjacent pairs share the communication barrier Lambda(1) equally.

    Parameters
    ----------
    betas : array_like
        The preliminary run's ladder.
    rejection : array_like
        Its pairs' rejection rates.
    num_levels : int, optional
        The new ladder's K (default: as many).

    Returns
    -------
    numpy.ndarray
        The inverse of the piecewise-linear Lambda at evenly spaced barrier values; beta_1
        and beta_K kept.
    """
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
