"""CartPole-v1 as a pure JAX function, transition for transition equal to gymnasium's.

Dynamics: gymnasium ``classic_control/cartpole.py`` (Barto, Sutton & Anderson 1983, Euler
integration, tau = 0.02), reward +1 on every step including the terminating one,
termination when |x| > 2.4 or |theta| > 12 degrees, truncation at 500 steps.
Computed in float32 (gymnasium uses float64; they agree to ~1e-6 after one step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp

from .base import Array, Environment, as_f32


class CartPoleState(NamedTuple):
    physics: Array  # [4] float32, gymnasium's layout (x, x_dot, theta, theta_dot)
    time: Array  # int32, steps taken so far


@dataclass(frozen=True)
class CartPole(Environment):
    name = "cartpole"
    kind = "cart-pole"
    gravity: float = 9.8
    masscart: float = 1.0
    masspole: float = 0.1
    length: float = 0.5  # half the pole's length
    force_mag: float = 10.0
    tau: float = 0.02
    theta_threshold_radians: float = 12 * 2 * math.pi / 360
    x_threshold: float = 2.4
    reset_bound: float = 0.05
    max_steps: int = 500
    obs_size: int = 4
    num_actions: int = 2

    def from_physics(self, x) -> CartPoleState:
        """State from gymnasium's ``env.unwrapped.state`` (x, x_dot, theta, theta_dot)."""
        return CartPoleState(as_f32(x).reshape(4), jnp.zeros((), jnp.int32))

    def observe(self, state: CartPoleState) -> Array:
        return state.physics

    def reset(self, key: Array) -> tuple[Array, CartPoleState]:
        b = self.reset_bound
        physics = jax.random.uniform(key, (4,), jnp.float32, -b, b)
        state = CartPoleState(physics, jnp.zeros((), jnp.int32))
        return physics, state

    reset_uniforms: ClassVar[int] = 4
    ends_early: ClassVar[bool] = True  # the pole falls: 9 to 500 steps

    def reset_from_uniforms(self, u: Array) -> tuple[Array, CartPoleState]:
        """The reset with U(-b, b) state from ``u [4]`` in [0, 1), as ``jax.random.uniform`` maps them."""
        b = self.reset_bound
        physics = jnp.maximum(-b, jnp.asarray(u, jnp.float32).reshape(4) * (jnp.float32(b) - jnp.float32(-b)) + jnp.float32(-b))
        return physics, CartPoleState(physics, jnp.zeros((), jnp.int32))

    def step(self, key: Array, state: CartPoleState, action: Array):
        self.check_action(action)
        x, x_dot, theta, theta_dot = state.physics
        total_mass = self.masspole + self.masscart
        polemass_length = self.masspole * self.length
        force = jnp.where(action == 1, self.force_mag, -self.force_mag).astype(jnp.float32)
        costheta = jnp.cos(theta)
        sintheta = jnp.sin(theta)
        temp = (force + polemass_length * theta_dot**2 * sintheta) / total_mass
        thetaacc = (self.gravity * sintheta - costheta * temp) / (
            self.length * (4.0 / 3.0 - self.masspole * costheta**2 / total_mass)
        )
        xacc = temp - polemass_length * thetaacc * costheta / total_mass
        physics = jnp.stack(
            [
                x + self.tau * x_dot,
                x_dot + self.tau * xacc,
                theta + self.tau * theta_dot,
                theta_dot + self.tau * thetaacc,
            ]
        )
        nx, _, ntheta, _ = physics
        terminated = (
            (nx < -self.x_threshold)
            | (nx > self.x_threshold)
            | (ntheta < -self.theta_threshold_radians)
            | (ntheta > self.theta_threshold_radians)
        )
        time = state.time + 1
        new_state = CartPoleState(physics, time)
        reward = jnp.float32(1.0)
        return physics, new_state, reward, terminated, self._truncated(time)
