"""Where a CAMEO step's time goes: cartpole, 8 chains x N = 20 episodes, the paper's Phi.

    python benchmarks/cameo_cost.py

Side by side, interleaved (median of 11), for prior-draw thetas (short episodes) and a
balancing controller (500-step episodes), the pieces of one vmapped step of
``cameo(model)`` (evaluation="rollout", refresh_current=True) timed on their own:
  rollout 2N      theta and theta' in one batched rollout (what the step simulates)
  Phi pass 2N     L of the 2N episodes (``cameo_step.score``: one pass, chunks of <= 320 rows)
  Phi update      ``curiosity.update``: normaliser + 5 Adam steps on 256 transitions
  Phi 0 steps     the same with no Adam step (normaliser, sampling set-up)
  step            the whole kernel step, and step / rollout 2N
"""

from __future__ import annotations

import pathlib
import sys

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc.episodes import curiosity as cn
from cameo_mcmc import models
from cameo_mcmc.episodes.controllers import cartpole_balancer
from cameo_mcmc.kernels.priors import as_log_prior
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # benchmarks/: timing
from timing import interleaved  # noqa: E402

from cameo_mcmc.kernels import cameo as kernel_module  # the module, not the function
from cameo_mcmc.kernels import cameo_model
from cameo_mcmc.kernels.cameo_step import score as step_score


def main(chains: int = 8, reps: int = 11):
    model = models.get("cartpole")
    config, prior, _ = cameo_model.configure(model)
    cfg, N = config.curiosity, config.num_episodes
    lp = as_log_prior(prior)
    base = cartpole_balancer(model.policy, 2.0)
    thetas = {
        "prior": jax.vmap(model.policy.init)(jax.random.split(jax.random.key(5), chains)),
        "balancing": jnp.asarray(base + 0.01 * np.random.default_rng(0).standard_normal((chains, base.size)),
                                 jnp.float32),
    }
    pair = jax.vmap(lambda t, k: jax.vmap(lambda tt, kk: cm.rollout(model.env, model.policy, tt, kk, N))(
        jnp.stack([t, t]), jax.random.split(k)))
    rollout2 = jax.jit(pair)
    score = jax.jit(jax.vmap(lambda p, tr: step_score(config, p, tr)[2]))
    no_steps = dataclasses.replace(cfg, train_steps=0)
    update = {c: jax.jit(jax.vmap(lambda p, k, tr, c=c: cn.update(c, p, k, jax.tree.map(lambda x: x[0], tr), 2)))
              for c in (cfg, no_steps)}
    kernel = kernel_module.build_kernel(config)
    step = jax.jit(jax.vmap(lambda k, s: kernel(k, s, lp)))
    init = jax.jit(jax.vmap(lambda x, k: kernel_module.init(config, x, k, lp)))
    keys = jax.random.split(jax.random.key(3), chains)
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}; cartpole, {chains} chains x {N} episodes, "
          f"Phi {cfg.hidden} units, {cfg.train_steps} Adam steps of {cfg.batch_size}; ms, median of {reps}")
    for where, th in thetas.items():
        states = init(th, jax.random.split(jax.random.key(1), chains))
        phis = states.curiosity
        both = rollout2(th, keys)
        fns = {
            "rollout 2N": lambda: rollout2(th, keys),
            "Phi pass 2N": lambda: score(phis, both),
            "Phi update": lambda: update[cfg](phis, keys, both),
            "Phi 0 steps": lambda: update[no_steps](phis, keys, both),
            "step": lambda: step(keys, states),
        }
        med = {k: 1e3 * v for k, v in interleaved(fns, reps).items()}
        length = float(both.lengths.mean())
        print(f"{where:9} (mean episode {length:5.1f} steps): "
              + ", ".join(f"{k} {v:.2f}" for k, v in med.items())
              + f"; step / rollout 2N {med['step'] / med['rollout 2N']:.2f}")


if __name__ == "__main__":
    main()
