"""What a rollout's compile time is made of: XLA backend compile of its parts, one env.

    python benchmarks/rollout_compile.py cartpole            # XLA's defaults, what users get
    XLA_FLAGS="--xla_backend_optimization_level=0 --xla_cpu_use_fusion_emitters=false" \\
        python benchmarks/rollout_compile.py cartpole        # the test suite's fast-compile flags

Prints the backend compile time (tracing and lowering excluded) of: ``rollout`` of 5 episodes;
the same with the action uniforms given (no threefry draws for the actions); the resets alone
(their keys and uniforms); and a bare ``lax.scan`` of the policy's ``act`` and the env's ``step``
over the horizon (no masks, no early exit, no draws). No compilation cache is used.
"""

from __future__ import annotations

import os
import sys
import time

os.environ["JAX_COMPILATION_CACHE_DIR"] = ""

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from cameo_mcmc import models  # noqa: E402
from cameo_mcmc.episodes.rollout import rollout  # noqa: E402


def compile_seconds(f, *args) -> float:
    lowered = jax.jit(f).trace(*args).lower()
    t0 = time.perf_counter()
    lowered.compile()
    return time.perf_counter() - t0


def main(name: str = "cartpole", num_episodes: int = 5) -> None:
    m = models.get(name)
    env, policy, E, H = m.env, m.policy, num_episodes, m.env.max_steps
    theta, key = policy.init(jax.random.key(1)), jax.random.key(0)
    u = jax.random.uniform(jax.random.key(2), (E, H, *policy.noise_shape))
    obs0, s0 = jax.vmap(env.reset)(jax.random.split(key, E))
    step_keys = jnp.broadcast_to(key, (E,))

    def bare(theta, s0, obs0, u):
        def body(carry, u_t):
            s, o = carry
            a, logp = policy.act(theta, o, u_t)
            no, ns, r, _, _ = jax.vmap(env.step)(step_keys, s, a)
            return (ns, no), (o, a, r, logp)
        return jax.lax.scan(body, (s0, obs0), jnp.moveaxis(u, 1, 0))

    parts = {
        "rollout": (lambda th, k: rollout(env, policy, th, k, E), theta, key),
        "rollout, action uniforms given": (lambda th, k, u: rollout(env, policy, th, k, E, action_uniforms=u),
                                           theta, key, u),
        "the resets alone": (lambda k: jax.vmap(env.reset)(jax.random.split(k, E)), key),
        "bare scan of act and step": (bare, theta, s0, obs0, u),
    }
    print(f"{name}, {E} episodes x {H} steps, XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}")
    for label, (f, *args) in parts.items():
        print(f"  {label:32s} {compile_seconds(f, *args):5.2f} s")


if __name__ == "__main__":
    main(*sys.argv[1:2])
