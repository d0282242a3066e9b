"""MountainCarContinuous-v0 as a pure JAX function, transition for transition equal to gymnasium's.

Dynamics: gymnasium ``classic_control/continuous_mountain_car.py``: force = clip(a, -1, 1),
v' = clip(v + 0.0015 force - 0.0025 cos(3 x), -0.07, 0.07), x' = clip(x + v', -1.2, 0.6), and
v' = 0 where x' sits on the left wall moving left; terminated at the flag (x' >= 0.45 and
v' >= 0); reward 100 on the terminating step minus 0.1 a^2 (the action as given, before the
clip, as gymnasium computes it); truncation at 999 steps; the reset draws x ~ U(-0.6, -0.4),
v = 0. The deceptive sparse task of continuous control: doing nothing costs nothing, and the
+100 comes only at the flag. Computed in float32, as gymnasium stores its state.

gymnax's port (``gymnax:MountainCarContinuous-v0``) zeroes a leftward velocity past the goal
instead of at the left wall, so it differs from gymnasium there (``tests/envs/test_continuous.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp

from .base import Array, Environment, as_f32


class MountainCarState(NamedTuple):
    physics: Array  # [2] float32, gymnasium's layout (position, velocity)
    time: Array  # int32, steps taken so far


@dataclass(frozen=True)
class ContinuousMountainCar(Environment):
    name = "mountaincar-continuous"
    kind = "mountain-car"
    goal_on_termination: ClassVar[bool] = True  # the only termination is the flag
    min_position: float = -1.2
    max_position: float = 0.6
    max_speed: float = 0.07
    goal_position: float = 0.45
    goal_velocity: float = 0.0
    power: float = 0.0015
    max_steps: int = 999
    obs_size: int = 2
    num_actions: int = 0
    action_low: tuple = (-1.0,)
    action_high: tuple = (1.0,)
    # the observation box (what a count-based novelty grids)
    obs_low: tuple = (-1.2, -0.07)
    obs_high: tuple = (0.6, 0.07)

    def from_physics(self, x) -> MountainCarState:
        """State from gymnasium's ``env.unwrapped.state`` (position, velocity)."""
        return MountainCarState(as_f32(x).reshape(2), jnp.zeros((), jnp.int32))

    def observe(self, state: MountainCarState) -> Array:
        return state.physics

    reset_uniforms: ClassVar[int] = 1
    # its episodes end at the flag, but the pool measured 0.93x lock-step at 64 exact-PM chains and
    # moves the Gaussian mean's last bit (docs/benchmarks.md): engine="auto" keeps lock-step here
    ends_early: ClassVar[bool] = False

    def reset_from_uniforms(self, u: Array) -> tuple[Array, MountainCarState]:
        """x ~ U(-0.6, -0.4) from ``u [1]`` in [0, 1), v = 0."""
        x = jnp.asarray(u, jnp.float32).reshape(()) * 0.2 - 0.6
        physics = jnp.stack([x, jnp.float32(0.0)])
        return physics, MountainCarState(physics, jnp.zeros((), jnp.int32))

    def reset(self, key: Array) -> tuple[Array, MountainCarState]:
        return self.reset_from_uniforms(jax.random.uniform(key, (1,), jnp.float32))

    def step(self, key: Array, state: MountainCarState, action: Array):
        self.check_action(action)
        a = jnp.asarray(action, jnp.float32).reshape(-1)[0]
        x, v = state.physics
        force = jnp.clip(a, self.action_low[0], self.action_high[0])
        v = jnp.clip(v + force * self.power - 0.0025 * jnp.cos(3 * x), -self.max_speed, self.max_speed)
        x = jnp.clip(x + v, self.min_position, self.max_position)
        v = jnp.where((x == self.min_position) & (v < 0), 0.0, v)
        terminated = (x >= self.goal_position) & (v >= self.goal_velocity)
        reward = jnp.where(terminated, 100.0, 0.0) - 0.1 * a**2
        time = state.time + 1
        physics = jnp.stack([x, v]).astype(jnp.float32)
        return physics, MountainCarState(physics, time), reward.astype(jnp.float32), terminated, self._truncated(time)
