"""A hand-written swing-up controller on our Pendulum-v1: what the policy class has to find.

    python benchmarks/pendulum_controller.py [--episodes 100]

Energy pumping far from upright (u = 2 sign(thdot) while E = thdot^2 / 2 + 15 cos(th) is below
its upright value 15, -2 sign(thdot) above it) and a PD law within 0.5 rad of upright
(u = -(10 th + 2 thdot)), torques clipped to [-2, 2]. Prints the mean return over fresh
episodes (gymnasium's resets) and its 5 / 50 / 95 % quantiles.
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

import cameo_mcmc as cm


def controller(obs):
    c, s, thd = obs
    th = jnp.arctan2(s, c)
    energy = 0.5 * thd**2 + 15.0 * c
    pump = 2.0 * jnp.sign(thd + 1e-6) * jnp.where(energy < 15.0, 1.0, -1.0)
    return jnp.clip(jnp.where(jnp.abs(th) < 0.5, -(10.0 * th + 2.0 * thd), pump), -2.0, 2.0)[None]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=100)
    args = ap.parse_args(argv)
    env = cm.envs.make("pendulum")

    def episode(key):
        obs, state = env.reset(key)

        def step(carry, _):
            obs, state, total = carry
            obs, state, r, _, _ = env.step(key, state, controller(obs))
            return (obs, state, total + r), None

        return jax.lax.scan(step, (obs, state, 0.0), None, env.max_steps)[0][2]

    returns = np.asarray(jax.jit(jax.vmap(episode))(jax.random.split(jax.random.key(0), args.episodes)))
    q = np.percentile(returns, [5, 50, 95])
    print(f"hand-written swing-up on pendulum, {args.episodes} episodes: mean return {returns.mean():.1f} "
          f"(5 % {q[0]:.1f}, median {q[1]:.1f}, 95 % {q[2]:.1f})")


if __name__ == "__main__":
    main()
