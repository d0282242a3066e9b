"""The info record every kernel's step returns: the shared core (``KernelInfo``), the episodes'
per-point means, and the readers ``core`` and ``kept`` (``kernels.base`` re-exports them).

Every kernel's info record (``PseudoMarginalInfo``, ``CAMEOInfo``, ``TemperingInfo``) begins
with the fields of ``KernelInfo``, in that order, under those names and types (written in each
kernel's source; tests/kernels/test_specs.py checks them), so the drivers, the tempering wrapper
and the InferenceData conversion read one shape: ``core(info)``."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ..envs.base import Array

__all__ = ["CORE_FIELDS", "EpisodeMeans", "KernelInfo", "core", "kept"]


class KernelInfo(NamedTuple):
    """The core of every kernel's info: one MH step of one chain.

    Attributes
    ----------
    acceptance_rate : Array
        min(1, exp(log MH ratio)); 0 for a non-finite proposal.
    is_accepted : Array
        bool.
    is_nonfinite : Array
        The proposal's estimate or prior was NaN or +-inf: rejected, counted.
    env_steps : Array
        int32, env steps simulated this step (0 for estimators without episodes).
    current_log_estimate, proposal_log_estimate : Array
        The log-estimates the MH test used.
    current_log_prior, proposal_log_prior : Array
        The log-priors it used.
    """

    acceptance_rate: Array
    is_accepted: Array
    is_nonfinite: Array
    env_steps: Array
    current_log_estimate: Array
    proposal_log_estimate: Array
    current_log_prior: Array
    proposal_log_prior: Array


CORE_FIELDS = KernelInfo._fields


class EpisodeMeans(NamedTuple):
    """What a point's episodes report (CAMEO's info's ``current_aux`` / ``proposal_aux``).

    Attributes
    ----------
    mean_return : Array
        Undiscounted, over the episodes scored (an IS estimate for a proposal under
        "bootstrap"/"td" without fallback).
    curiosity_error : Array
        The curiosity term: mean L over the episodes scored, or the novelty bonus B.
    mean_length : Array
        Mean episode length.
    """

    mean_return: Array
    curiosity_error: Array
    mean_length: Array


def core(info: Any) -> KernelInfo:
    """The ``KernelInfo`` part of any of our kernels' infos (a view, no copy).

    Parameters
    ----------
    info : NamedTuple
        A kernel's info (its first fields are ``CORE_FIELDS``).

    Returns
    -------
    KernelInfo
    """
    return KernelInfo(*(getattr(info, f) for f in CORE_FIELDS))


def kept(info: Any, proposal: Any, current: Any) -> Any:
    """The value at the point the chain holds after the step (numpy, host side).

    Parameters
    ----------
    info : NamedTuple
        Its ``is_accepted`` chooses.
    proposal, current : array_like
        Values at the proposal and the current point (any shapes that broadcast).

    Returns
    -------
    numpy.ndarray
        ``proposal`` where accepted, ``current`` elsewhere.
    """
    return np.where(np.asarray(info.is_accepted), np.asarray(proposal), np.asarray(current))
