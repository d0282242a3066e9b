"""The functional environment interface shared by every JAX environment.

Modelled on gymnax: an environment is an immutable (hashable) object whose fields are its
parameters; ``reset`` and ``step`` are pure functions of a key, a state pytree and an
action, so a whole episode is one ``lax.scan`` and a batch of episodes one ``vmap``.
There is no auto-reset: a rollout masks what follows the end of an episode.
"""

from __future__ import annotations

from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array


def is_concrete(x: Any) -> bool:
    """True when ``x`` holds a value now (not a tracer inside jit/vmap/grad)."""
    return not isinstance(x, jax.core.Tracer)


class Environment:
    """Base class: subclasses are frozen dataclasses and define the methods below.

    Attributes every environment has: ``name``, ``kind``, ``obs_size``, ``num_actions``,
    ``max_steps`` (truncation horizon) and ``stochastic`` (whether ``step`` uses its key;
    rollouts skip per-step key splitting for deterministic environments).

    Action spaces: discrete ``{0, ..., num_actions - 1}`` (``action_low`` empty), or a box
    ``[action_low, action_high]`` of ``action_size`` reals (``continuous``; ``num_actions`` is
    then 0 and an action is a float32 vector ``[action_size]``).
    """

    name: ClassVar[str] = "environment"
    # What the behaviour figures draw (``diagnostics.behaviour_views``): "grid", "cart-pole",
    # "acrobot", "pendulum", "mountain-car" (the observation layouts of gymnasium's tasks) or
    # "generic" (returns and the first two observation components).
    kind: ClassVar[str] = "generic"
    stochastic: ClassVar[bool] = False
    obs_size: int
    num_actions: int
    max_steps: int

    # How many U(0, 1) numbers a reset consumes (0: the reset is deterministic), and the reset
    # as a function of them: what common random numbers need (``rollout(reset_uniforms=)``).
    reset_uniforms: ClassVar[int] = 0

    # What ``engine="auto"`` reads (``episodes.engines.pool_pays``): whether episodes end early
    # often enough that a lock-step batch pads more than the slot pool's bookkeeping costs (set
    # where measured, docs/benchmarks.md), and whether a step is a table lookup (so it does not).
    ends_early: ClassVar[bool] = False
    tabular: ClassVar[bool] = False

    # A box action space's finite bounds, one per action component; () for a discrete space.
    action_low: tuple = ()
    action_high: tuple = ()

    @property
    def continuous(self) -> bool:
        """Whether actions are real vectors in ``[action_low, action_high]``."""
        return len(self.action_low) > 0

    @property
    def action_size(self) -> int:
        """The number of components of a continuous action (0 for a discrete space)."""
        return len(self.action_low)

    @property
    def action_width(self) -> int:
        """The width of an action as a network's input: one-hot ``num_actions``, or ``action_size``."""
        return self.action_size if self.continuous else self.num_actions

    def reset(self, key: Array) -> tuple[Array, Any]:  # pragma: no cover - interface
        raise NotImplementedError

    def reset_from_uniforms(self, u: Array) -> tuple[Array, Any]:
        """The reset driven by ``u [reset_uniforms]`` in [0, 1): equal in law to ``reset(key)``.
        Deterministic resets ignore ``u``."""
        if self.reset_uniforms:  # pragma: no cover - interface
            raise NotImplementedError
        return self.reset(jax.random.key(0))

    def step(self, key: Array, state: Any, action: Array):  # pragma: no cover
        """Return ``obs, state, reward, terminated, truncated`` for one transition."""
        raise NotImplementedError

    def observe(self, state: Any) -> Array:  # pragma: no cover - interface
        raise NotImplementedError

    def check_action(self, action: Any) -> None:
        """Raise ``ValueError`` for a concrete action outside ``{0, ..., num_actions-1}``.

        Traced actions cannot be checked without a device round trip; the JAX path
        clips them instead (policies only ever produce valid actions). A continuous action
        must be ``action_size`` finite reals (the task clips them to its box, as gymnasium does).
        """
        if not is_concrete(action):
            return
        a = np.asarray(action)
        if self.continuous:
            if a.dtype.kind not in "fiu" or a.shape != (self.action_size,) or not np.all(np.isfinite(a)):
                raise ValueError(f"action must be {self.action_size} finite real(s) for {self.name}, "
                                 f"got {a.tolist()!r} (dtype {a.dtype})")
            return
        if a.dtype.kind not in "iub":
            raise ValueError(
                f"action must be an integer in [0, {self.num_actions - 1}], got dtype {a.dtype}"
            )
        if a.size and (a.min() < 0 or a.max() >= self.num_actions):
            raise ValueError(
                f"action must be in [0, {self.num_actions - 1}] for {self.name}, got {a.tolist()}"
            )

    def _truncated(self, time: Array) -> Array:
        """Gymnasium's TimeLimit: truncated once ``max_steps`` steps have been taken."""
        return time >= self.max_steps


def as_f32(x: Any) -> Array:
    return jnp.asarray(x, dtype=jnp.float32)
