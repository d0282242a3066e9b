"""Cost of one step of each move against the bare rollouts of the episodes it simulates.

On cartpole (model defaults: N = 5, the correlated kernel), 8 chains at a balancing controller
(every episode runs its 500 steps) and proposals of sigma = 0.02 (so the proposed policies
balance too, and a step's episodes are N full episodes):

  step  jit of the kernel's step over the chains (``pm``, ``langevin``, ``de``);
  bare  jit(vmap(rollout)) of N episodes per chain at the same positions: the same env steps
        (printed), the floor a step cannot go below. For the correlated kernels (``pm``,
        ``langevin`` on the model's default correlation) the episodes' action uniforms are
        given (Phi of the state's noise), as the kernels give them; for ``de`` (uncorrelated)
        ``rollout`` draws them.

The ratio step / bare is the move's overhead (the Langevin kernel's backward pass over the
stored steps, DE's gathers). Median of ``--reps`` timed calls after one compiling call.

    python benchmarks/move_cost.py [--quick] [--summary FILE]
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr

from cameo_mcmc import models
from cameo_mcmc.episodes.controllers import cartpole_balancer
from cameo_mcmc.episodes.rollout import rollout
from cameo_mcmc.kernels.base import step_all
from mh_step import median_time
from summary import record

CHAINS, SIGMA = 8, 0.02


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--summary", default=None)
    args = ap.parse_args(argv)
    reps = 5 if args.quick else 20
    model = models.get("cartpole")
    n = model.defaults["num_episodes"]
    base = cartpole_balancer(model.policy, gain=2.0)
    thetas = jnp.asarray(base + 0.01 * np.random.default_rng(0).standard_normal((CHAINS, base.size)), jnp.float32)

    noise = jax.random.normal(jax.random.key(7), (CHAINS, n, model.env.max_steps))

    def bare(correlated):
        def one(k, th, u):
            return rollout(model.env, model.policy, th, k, n, action_uniforms=ndtr(u) if correlated else None)
        fn = jax.jit(jax.vmap(lambda k, th, u: one(k, th, u).lengths.sum()))
        t = median_time(lambda r: fn(jax.random.split(jax.random.key(100 + r), CHAINS), thetas, noise), reps)
        return t, int(np.asarray(fn(jax.random.split(jax.random.key(0), CHAINS), thetas, noise)).sum())

    floors = {True: bare(True), False: bare(False)}
    print(f"cartpole, {CHAINS} chains at a balancing controller, N = {n}, sigma = {SIGMA}; bare rollouts "
          f"{floors[True][0] * 1e3:.1f} ms with given uniforms, {floors[False][0] * 1e3:.1f} ms drawing them "
          f"({floors[True][1]} env steps)")
    print(f"{'move':10} {'env steps':>9} {'step ms':>8} {'step / bare':>11}")
    for kernel in ("pm", "langevin", "de"):
        hyper = {"jitter": SIGMA, "utility": "exp-mean"} if kernel == "de" else {"sigma": SIGMA}
        algo = model.algorithm(kernel, **hyper)
        states = jax.vmap(algo.init)(thetas, jax.random.split(jax.random.key(1), CHAINS))
        step = jax.jit(lambda keys, s, a=algo: step_all(a, keys, s))
        t = median_time(lambda r: step(jax.random.split(jax.random.key(200 + r), CHAINS), states)[0].position, reps)
        env = int(np.asarray(step(jax.random.split(jax.random.key(0), CHAINS), states)[1].env_steps).sum())
        t_bare = floors[kernel != "de"][0]
        print(f"{kernel:10} {env:9d} {t * 1e3:8.1f} {t / t_bare:11.2f}")
        record(args.summary, f"{kernel} step / its bare rollouts (cartpole, balancing)", t / t_bare, "x",
               "<= 1.3")


if __name__ == "__main__":
    main()
