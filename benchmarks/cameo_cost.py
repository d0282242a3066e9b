"""Where a CAMEO step's time goes: cartpole, 8 chains x 20 balancing episodes.

    python benchmarks/cameo_cost.py

Times one vmapped ``cameo`` step (median of 7) without the curiosity network, with it but
no training (scoring both points with Phi), with the default 5 Adam steps of 256
transitions, and with minibatches of 128.
"""

import time

import jax
import jax.numpy as jnp
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.controllers import cartpole_balancer

SETTINGS = [
    ("no curiosity network (mu = 1)", dict(mu=1.0, curiosity=None)),
    ("Phi scores both points, no training", dict(curiosity=dict(train_steps=0))),
    ("default: + 5 Adam steps of 256", {}),
    ("5 Adam steps of 128", dict(curiosity=dict(batch_size=128))),
]


def main(chains: int = 8):
    model = models.get("cartpole")
    base = cartpole_balancer(model.policy, 2.0)
    thetas = jnp.asarray(base + 0.01 * np.random.default_rng(0).standard_normal((chains, base.size)),
                         jnp.float32)
    for label, kw in SETTINGS:
        alg = cm.cameo(model, **kw)
        states = jax.jit(jax.vmap(alg.init))(thetas, jax.random.split(jax.random.key(1), chains))
        step = jax.jit(jax.vmap(alg.step))
        jax.block_until_ready(step(jax.random.split(jax.random.key(2), chains), states))
        times = []
        for r in range(7):
            t0 = time.perf_counter()
            jax.block_until_ready(step(jax.random.split(jax.random.key(3 + r), chains), states))
            times.append(time.perf_counter() - t0)
        print(f"{label:40} {1e3 * np.median(times):7.1f} ms per step")


if __name__ == "__main__":
    main()
