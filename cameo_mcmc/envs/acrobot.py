"""Acrobot-v1 as a pure JAX function, transition for transition equal to gymnasium's.

Gymnasium ``classic_control/acrobot.py`` with its defaults: Sutton & Barto's "book"
dynamics, one RK4 step of dt = 0.2 with the torque held constant, angles wrapped to
[-pi, pi] the way gymnasium's ``wrap`` loops do, velocities clipped to 4*pi and 9*pi,
reward -1 per step and 0 on the terminal step, termination when the tip is one link
length above the pivot, truncation at 500 steps. float32 throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp

from .base import Array, Environment, as_f32

PI = math.pi


class AcrobotState(NamedTuple):
    physics: Array  # [4] float32, gymnasium's layout (theta1, theta2, dtheta1, dtheta2)
    time: Array  # int32


def wrap(x: Array, m: float, M: float) -> Array:
    """Gymnasium's ``wrap``: subtract/add (M - m) until m <= x <= M (x == M stays)."""
    diff = M - m
    above = jnp.ceil((x - M) / diff)
    below = jnp.ceil((m - x) / diff)
    return jnp.where(x > M, x - above * diff, jnp.where(x < m, x + below * diff, x))


@dataclass(frozen=True)
class Acrobot(Environment):
    name = "acrobot"
    kind = "acrobot"
    dt: float = 0.2
    link_length_1: float = 1.0
    link_mass_1: float = 1.0
    link_mass_2: float = 1.0
    link_com_pos_1: float = 0.5
    link_com_pos_2: float = 0.5
    link_moi: float = 1.0
    max_vel_1: float = 4 * PI
    max_vel_2: float = 9 * PI
    reset_bound: float = 0.1
    max_steps: int = 500
    obs_size: int = 6
    num_actions: int = 3

    def from_physics(self, x) -> AcrobotState:
        """State from gymnasium's ``env.unwrapped.state`` (theta1, theta2, dtheta1, dtheta2)."""
        return AcrobotState(as_f32(x).reshape(4), jnp.zeros((), jnp.int32))

    def observe(self, state: AcrobotState) -> Array:
        t1, t2, d1, d2 = state.physics
        return jnp.stack([jnp.cos(t1), jnp.sin(t1), jnp.cos(t2), jnp.sin(t2), d1, d2])

    def reset(self, key: Array) -> tuple[Array, AcrobotState]:
        b = self.reset_bound
        state = AcrobotState(
            jax.random.uniform(key, (4,), jnp.float32, -b, b), jnp.zeros((), jnp.int32)
        )
        return self.observe(state), state

    reset_uniforms: ClassVar[int] = 4
    ends_early: ClassVar[bool] = True  # the tip rises: 60 to 500 steps

    def reset_from_uniforms(self, u: Array) -> tuple[Array, AcrobotState]:
        """The reset with U(-b, b) state from ``u [4]`` in [0, 1), as ``jax.random.uniform`` maps them."""
        b = self.reset_bound
        low, high = jnp.float32(-b), jnp.float32(b)
        state = AcrobotState(jnp.maximum(-b, jnp.asarray(u, jnp.float32).reshape(4) * (high - low) + low),
                             jnp.zeros((), jnp.int32))
        return self.observe(state), state

    def _dsdt(self, s: Array, torque: Array) -> Array:
        m1, m2 = self.link_mass_1, self.link_mass_2
        l1 = self.link_length_1
        lc1, lc2 = self.link_com_pos_1, self.link_com_pos_2
        i1 = i2 = self.link_moi
        g = 9.8
        theta1, theta2, dtheta1, dtheta2 = s
        d1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * jnp.cos(theta2)) + i1 + i2
        d2 = m2 * (lc2**2 + l1 * lc2 * jnp.cos(theta2)) + i2
        phi2 = m2 * lc2 * g * jnp.cos(theta1 + theta2 - PI / 2.0)
        phi1 = (
            -m2 * l1 * lc2 * dtheta2**2 * jnp.sin(theta2)
            - 2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * jnp.sin(theta2)
            + (m1 * lc1 + m2 * l1) * g * jnp.cos(theta1 - PI / 2)
            + phi2
        )
        ddtheta2 = (
            torque + d2 / d1 * phi1 - m2 * l1 * lc2 * dtheta1**2 * jnp.sin(theta2) - phi2
        ) / (m2 * lc2**2 + i2 - d2**2 / d1)
        ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
        return jnp.stack([dtheta1, dtheta2, ddtheta1, ddtheta2])

    def step(self, key: Array, state: AcrobotState, action: Array):
        self.check_action(action)
        torque = (jnp.asarray(action, jnp.float32) - 1.0)  # AVAIL_TORQUE = [-1, 0, 1]
        y0 = state.physics
        dt = self.dt
        dt2 = dt / 2.0
        k1 = self._dsdt(y0, torque)
        k2 = self._dsdt(y0 + dt2 * k1, torque)
        k3 = self._dsdt(y0 + dt2 * k2, torque)
        k4 = self._dsdt(y0 + dt * k3, torque)
        ns = y0 + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        physics = jnp.stack(
            [
                wrap(ns[0], -PI, PI),
                wrap(ns[1], -PI, PI),
                jnp.clip(ns[2], -self.max_vel_1, self.max_vel_1),
                jnp.clip(ns[3], -self.max_vel_2, self.max_vel_2),
            ]
        ).astype(jnp.float32)
        terminated = -jnp.cos(physics[0]) - jnp.cos(physics[1] + physics[0]) > 1.0
        time = state.time + 1
        new_state = AcrobotState(physics, time)
        reward = jnp.where(terminated, 0.0, -1.0).astype(jnp.float32)
        return self.observe(new_state), new_state, reward, terminated, self._truncated(time)
