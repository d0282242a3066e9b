"""Validation of kernel hyperparameters: clear errors before anything is traced."""

from __future__ import annotations

import math
from typing import Any

import jax.numpy as jnp
import numpy as np

from ..envs.base import Array, is_concrete

__all__ = ["COMMON_RESETS", "CORRELATION", "CURIOSITY", "CURIOSITY_OPTIONS", "ENGINE", "OWNERS", "PRIOR",
           "PROPOSAL", "REFRESH", "SHARED", "TARGET", "UTILITY", "check_correlation", "check_known", "check_sigma",
           "choice", "common_resets", "count", "discount", "flag", "merge", "number", "positive", "resolve", "scale",
           "unit_interval"]

# The hyperparameters' names, each written once: a kernel's list is a sum of these groups and its
# own names (tests/kernels/test_options.py walks the package for a name in two lists).
PROPOSAL = ("sigma",)  # the random walk's scale
TARGET = ("temperature", "num_episodes", "gamma")  # exp(G / T) over N episodes, G discounted by gamma
PRIOR = ("prior",)
UTILITY = ("utility",)  # mean-exp (the paper's) or exp-mean
CORRELATION = ("correlation",)  # rho of the episodes' Crank-Nicolson noise
COMMON_RESETS = ("common_resets",)  # the resets from that noise too
ENGINE = ("engine",)  # what runs the episodes (episodes.engines)
REFRESH = ("refresh_current",)  # MCwM's re-estimated current point
CURIOSITY = ("curiosity", "curiosity_weight")  # a novelty or the paper's Phi, and its weight
CURIOSITY_OPTIONS = ("curiosity_options",)  # a novelty estimator's options
SHARED = PROPOSAL + TARGET + PRIOR  # what every random-walk kernel reads from model.defaults (resolve)


def number(name: str, value: Any, what: str = "a number") -> float:
    """``value`` as a float (a bool, a string, a sequence or None refused).

    Parameters
    ----------
    name : str
        The hyperparameter's name, for the message.
    value : any
        What was given.
    what : str
        What it must be, for the message.

    Returns
    -------
    float
        A bad value is a ``ValueError`` naming ``name``.
    """
    if isinstance(value, (bool, str)) or np.ndim(value) != 0:
        raise ValueError(f"{name} must be {what}, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {value!r}") from None


def positive(name: str, value: Any) -> float:
    """A finite number > 0.

    Parameters
    ----------
    name : str
        The hyperparameter's name, for the message.
    value : any
        What was given.

    Returns
    -------
    float
        A bad value is a ``ValueError`` naming ``name``.
    """
    v = number(name, value, "a number > 0")
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"{name} must be > 0 (and finite), got {value!r}")
    return v


def count(name: str, value: Any) -> int:
    """An integer >= 1 (a bool refused).

    Parameters
    ----------
    name : str
        The hyperparameter's name, for the message.
    value : any
        What was given.

    Returns
    -------
    int
        A bad value is a ``ValueError`` naming ``name``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def discount(name: str, value: Any) -> float:
    """A discount factor in (0, 1].

    Parameters
    ----------
    name : str
        The hyperparameter's name, for the message.
    value : any
        What was given.

    Returns
    -------
    float
        A bad value is a ``ValueError`` naming ``name``.
    """
    v = number(name, value, "a number in (0, 1]")
    if not 0.0 < v <= 1.0:
        raise ValueError(f"{name} must be in (0, 1], got {value!r}")
    return v


def unit_interval(name: str, value: Any) -> float:
    """A number in [0, 1].

    Parameters
    ----------
    name : str
        The hyperparameter's name, for the message.
    value : any
        What was given.

    Returns
    -------
    float
        A bad value is a ``ValueError`` naming ``name``.
    """
    v = number(name, value, "a number in [0, 1]")
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")
    return v


def flag(name: str, value: Any) -> bool:
    """True or False (no other truthy value).

    Parameters
    ----------
    name : str
        The hyperparameter's name, for the message.
    value : any
        What was given.

    Returns
    -------
    bool
        A bad value is a ``ValueError`` naming ``name``.
    """
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def common_resets(value: Any, correlation: Any) -> bool:
    """``common_resets``: a bool, and True only with a correlation (the correlated kernel's).

    Parameters
    ----------
    value : any
        What was given.
    correlation : float or None
        The kernel's rho.

    Returns
    -------
    bool
    """
    v = flag("common_resets", value)
    if v and correlation is None:
        raise ValueError("common_resets is the correlated kernel's: pass correlation= too")
    return v


def choice(name: str, value: Any, options: tuple[str, ...]) -> str:
    """One of ``options``.

    Parameters
    ----------
    name : str
        The hyperparameter's name, for the message.
    value : any
        What was given.
    options : tuple of str
        The names allowed.

    Returns
    -------
    str
        A bad value is a ``ValueError`` naming ``name`` and the options.
    """
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} must be one of {options}, got {value!r}")
    return value


def scale(name: str, value: Any):
    """A proposal scale, validated.

    Parameters
    ----------
    name : str
        The hyperparameter's name, for the message.
    value : any
        A number > 0, a vector of positive per-component scales, or a square, finite,
        non-singular scale matrix S (the move S z has covariance S S^T).

    Returns
    -------
    float or numpy.ndarray
        A float or a float64 array; a traced value is returned as it is.
    """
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
    """Refuse a hyperparameter a kernel does not take.

    Parameters
    ----------
    given : iterable of str
        The names given.
    allowed : tuple of str
        The kernel's.
    kernel : str
        Its name.

    Returns
    -------
    None
        Raises ``ValueError`` in one line: whose the name is (``OWNERS``) and what ``kernel``
        takes.
    """
    unknown = sorted(set(given) - set(allowed))
    if not unknown:
        return
    owners = lambda k: [o for o in OWNERS.get(k, ()) if o != kernel]  # noqa: E731
    whose = "; ".join(f"{k} is {', '.join(o)}'s" for k in unknown if (o := owners(k)))
    raise ValueError(f"unknown hyperparameter(s) {unknown} for {kernel}" + (f" ({whose})" if whose else "")
                     + f"; {kernel} takes: {sorted(allowed)}")


def merge(defaults: dict, overrides: dict, allowed: tuple[str, ...], kernel: str) -> dict:
    """The defaults of ``allowed`` names overridden by what is given (None: the default).

    Parameters
    ----------
    defaults : dict
        A model's defaults.
    overrides : dict
        The hyperparameters given (``check_known`` first).
    allowed : tuple of str
        The kernel's names.
    kernel : str
        Its name, for the message.

    Returns
    -------
    dict
    """
    check_known(overrides, allowed, kernel)
    out = {k: defaults.get(k) for k in allowed if k in defaults}
    out.update({k: v for k, v in overrides.items() if v is not None})
    return out


def resolve(defaults: dict, hyper: dict, allowed: tuple[str, ...], kernel: str) -> dict:
    """A model's defaults overridden by ``hyper``, with what every model kernel shares validated.

    Parameters
    ----------
    defaults : dict
        The model's ``defaults``.
    hyper : dict
        The hyperparameters given (only ``allowed`` names).
    allowed : tuple of str
        The kernel's names.
    kernel : str
        Its name, for the messages.

    Returns
    -------
    dict
        sigma, temperature, num_episodes and gamma validated; the rest as merged.
    """
    h = merge(defaults, hyper, allowed, kernel)
    h["sigma"] = scale("sigma", h["sigma"])
    h["temperature"] = positive("temperature", h["temperature"])
    h["num_episodes"] = count("num_episodes", h["num_episodes"])
    h["gamma"] = discount("gamma", h["gamma"])
    return h


def check_sigma(sigma: Any) -> Array:
    """sigma as the kernel uses it.

    Parameters
    ----------
    sigma : float, array or matrix
        A scale, per-component scales or a scale matrix (a traced value passes unchecked).

    Returns
    -------
    Array
        float32, validated by ``hyperparameters.scale`` (one-line error otherwise).
    """
    if not is_concrete(sigma):
        return sigma
    return jnp.asarray(scale("sigma", sigma), jnp.float32)


def check_correlation(correlation: Any, noise_shape: Any) -> tuple[float | None, tuple[int, ...] | None]:
    """The correlated kernel's rho and noise shape, validated.

    Parameters
    ----------
    correlation : float or None
        rho in [0, 1); None is the uncorrelated kernel.
    noise_shape : tuple of int or None
        Required with ``correlation``, refused without it.

    Returns
    -------
    tuple
        ``(rho, shape)`` or ``(None, None)``.
    """
    if correlation is None:
        if noise_shape is not None:
            raise ValueError("noise_shape is the correlated kernel's: pass correlation= too")
        return None, None
    if isinstance(correlation, bool) or not isinstance(correlation, (int, float, np.floating)) \
            or not 0.0 <= float(correlation) < 1.0:
        raise ValueError(f"correlation must be a number in [0, 1) (rho of the Crank-Nicolson move), got {correlation!r}")
    try:
        shape = tuple(int(d) for d in noise_shape)
    except TypeError:
        raise ValueError(f"correlation needs noise_shape, the shape of the estimator's N(0, I) "
                         f"noise (a tuple of ints), got {noise_shape!r}") from None
    if any(d < 1 for d in shape):
        raise ValueError(f"noise_shape must have positive sizes, got {shape}")
    return float(correlation), shape
