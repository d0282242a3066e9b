"""Pendulum-v1 as a pure JAX function, transition for transition equal to gymnasium's.

Dynamics: gymnasium ``classic_control/pendulum.py``: torque u = clip(a, -2, 2),
thdot' = clip(thdot + (3 g / (2 l) sin th + 3 / (m l^2) u) dt, -8, 8), th' = th + thdot' dt,
reward -(normalise(th)^2 + 0.1 thdot^2 + 0.001 u^2) from the state before the step, no
termination, truncation at 200 steps; the reset draws th ~ U(-pi, pi), thdot ~ U(-1, 1).
Observation (cos th, sin th, thdot). A continuous action space: one torque in [-2, 2].
Computed in float32 (gymnasium uses float64).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp

from .base import Array, Environment, as_f32


class PendulumState(NamedTuple):
    physics: Array  # [2] float32, gymnasium's layout (th, thdot)
    time: Array  # int32, steps taken so far


def angle_normalize(x: Array) -> Array:
    return ((x + jnp.pi) % (2 * jnp.pi)) - jnp.pi


@dataclass(frozen=True)
class Pendulum(Environment):
    name = "pendulum"
    kind = "pendulum"
    max_speed: float = 8.0
    max_torque: float = 2.0
    dt: float = 0.05
    g: float = 10.0
    m: float = 1.0
    length: float = 1.0
    max_steps: int = 200
    obs_size: int = 3
    num_actions: int = 0
    action_low: tuple = (-2.0,)
    action_high: tuple = (2.0,)
    obs_low: tuple = (-1.0, -1.0, -8.0)  # the observation box (what a count-based novelty grids)
    obs_high: tuple = (1.0, 1.0, 8.0)

    def from_physics(self, x) -> PendulumState:
        """State from gymnasium's ``env.unwrapped.state`` (th, thdot)."""
        return PendulumState(as_f32(x).reshape(2), jnp.zeros((), jnp.int32))

    def observe(self, state: PendulumState) -> Array:
        th, thdot = state.physics
        return jnp.stack([jnp.cos(th), jnp.sin(th), thdot])

    reset_uniforms: ClassVar[int] = 2

    def reset_from_uniforms(self, u: Array) -> tuple[Array, PendulumState]:
        """th ~ U(-pi, pi), thdot ~ U(-1, 1) from ``u [2]`` in [0, 1)."""
        high = jnp.array([jnp.pi, 1.0], jnp.float32)
        physics = jnp.asarray(u, jnp.float32).reshape(2) * (2 * high) - high
        state = PendulumState(physics, jnp.zeros((), jnp.int32))
        return self.observe(state), state

    def reset(self, key: Array) -> tuple[Array, PendulumState]:
        return self.reset_from_uniforms(jax.random.uniform(key, (2,), jnp.float32))

    def step(self, key: Array, state: PendulumState, action: Array):
        self.check_action(action)
        th, thdot = state.physics
        u = jnp.clip(jnp.asarray(action, jnp.float32).reshape(-1)[0], -self.max_torque, self.max_torque)
        cost = angle_normalize(th) ** 2 + 0.1 * thdot**2 + 0.001 * u**2
        newthdot = thdot + (3 * self.g / (2 * self.length) * jnp.sin(th) + 3.0 / (self.m * self.length**2) * u) * self.dt
        newthdot = jnp.clip(newthdot, -self.max_speed, self.max_speed)
        physics = jnp.stack([th + newthdot * self.dt, newthdot])
        time = state.time + 1
        new_state = PendulumState(physics, time)
        return self.observe(new_state), new_state, -cost, jnp.bool_(False), self._truncated(time)
