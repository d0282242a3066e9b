"""The Metropolis-Hastings acceptance shared by every kernel (PM, MCwM, CAMEO, tempered levels).

For a proposal with log-estimate and log-prior (l', p') against the current point's (l, p):
log alpha = (l' + p') - (l + p) + h, where h = log q(x | x') - log q(x' | x) is the Hastings term
of an asymmetric proposal (0 for the symmetric random walk and DE moves; the Langevin kernel's),
accepted with probability min(1, exp(log alpha)) by BlackJAX's
``static_binomial_sampling``. A proposal whose estimate is NaN or +-inf, or whose prior is NaN
or +inf, or whose Hastings term is not finite, is rejected and flagged (docs/design.md §3: rejected and counted, never accepted).
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
from blackjax.mcmc.proposal import static_binomial_sampling

from ..envs.base import Array

__all__ = ["metropolis_hastings"]


def metropolis_hastings(key: Array, new_log_estimate: Array, new_log_prior: Array,
                        log_estimate: Array, log_prior: Array, current: Any, proposed: Any,
                        log_hastings: Array = 0.0):
    """The MH test of a proposal against the current point (module docstring).

    Parameters
    ----------
    key : Array
        The test's key.
    new_log_estimate, new_log_prior : Array
        The proposal's log-estimate and log-prior.
    log_estimate, log_prior : Array
        The current point's.
    current, proposed : pytree
        What is kept (any pytrees of the same structure).
    log_hastings : Array
        log q(current | proposed) - log q(proposed | current); 0 for a symmetric proposal.

    Returns
    -------
    tuple
        ``(kept, accepted, acceptance_rate, nonfinite)``: ``kept`` is ``proposed`` or
        ``current``; ``nonfinite`` flags a proposal rejected for a non-finite term.
    """
    nonfinite = (~jnp.isfinite(new_log_estimate) | jnp.isnan(new_log_prior) | (new_log_prior == jnp.inf)
                 | ~jnp.isfinite(log_hastings))
    log_ratio = (new_log_estimate + new_log_prior) - (log_estimate + log_prior) + log_hastings
    log_ratio = jnp.where(nonfinite | jnp.isnan(log_ratio), -jnp.inf, log_ratio)
    kept, (accepted, p_accept, _) = static_binomial_sampling(key, log_ratio, current, proposed)
    return kept, accepted, p_accept, nonfinite
