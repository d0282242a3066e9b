"""The curiosity weight along the chain (docs/design.md §4).

CAMEO's log-target at step k is log p(theta) + log U_N(theta) + w_k B_k(theta's episodes), B_k the
novelty estimator's bonus. ``CuriositySchedule(weight, explore_steps, anneal_steps)``:

- w_k = ``weight`` for k < explore_steps - anneal_steps,
- falls linearly to 0 over the last ``anneal_steps`` steps of the exploration phase,
- w_k = 0 from step ``explore_steps`` on: the chain is then the exact pseudo-marginal chain of
  p(theta) E[exp(G / T)], and its draws are the retained ones.

``explore_steps=None`` is the paper's always-on curiosity: the target moves with the estimator
for the whole run (adaptive MCMC), and no draw comes from the task's own target.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp

from ..envs.base import Array

__all__ = ["CuriositySchedule"]


@dataclass(frozen=True)
class CuriositySchedule:
    """w_k along the chain (module docstring); ``schedule(step)`` is w at that step.

    Attributes
    ----------
    weight : float
        w before the anneal, finite and >= 0.
    explore_steps : int or None
        The step from which w = 0 (None: always on).
    anneal_steps : int
        The linear ramp's length, ending at ``explore_steps`` (0: a step down).
    """

    weight: float
    explore_steps: int | None = None
    anneal_steps: int = 0

    def __post_init__(self):
        w = self.weight
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not 0 <= w < float("inf"):
            raise ValueError(f"curiosity_weight must be a finite number >= 0, got {w!r}")
        e, a = self.explore_steps, self.anneal_steps
        if e is not None and (isinstance(e, bool) or not isinstance(e, int) or e < 0):
            raise ValueError(f"explore_steps must be an integer >= 0 or None (always on), got {e!r}")
        if isinstance(a, bool) or not isinstance(a, int) or a < 0 or (e is not None and a > e):
            raise ValueError(f"anneal_steps must be an integer in [0, explore_steps], got {a!r}")

    @property
    def anneals(self) -> bool:
        """The weight reaches 0: the draws from ``explore_steps`` on have a fixed target."""
        return self.explore_steps is not None or self.weight == 0

    def __call__(self, step: Array) -> Array:
        """w at (int) step ``step``."""
        w = jnp.float32(self.weight)
        if self.explore_steps is None:
            return jnp.broadcast_to(w, jnp.shape(step))
        k = jnp.asarray(step, jnp.float32)
        end = jnp.float32(self.explore_steps)
        ramp = jnp.clip((end - k) / max(self.anneal_steps, 1), 0.0, 1.0) if self.anneal_steps else (k < end)
        return w * jnp.asarray(ramp, jnp.float32)
