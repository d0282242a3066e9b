"""Cost of one step of CAMEO with a shared novelty estimator against its bare rollouts.

In one run, for C chains x the model's N episodes, at prior draws of theta:
  step   jit of the population step of ``cameo(model, curiosity=KIND)`` in its exploration
         phase (weight > 0: both points scored by the estimator, the estimator updated from
         every chain's current episodes);
  bare   jit(vmap(rollout)) of exactly the N episodes of the proposal that step simulates
         (same thetas, same keys: the exact chain keeps the current point's episodes), the
         floor a step cannot go below;
  pm     the model's exact pseudo-marginal step (no curiosity) at the same thetas.
Rows: counts on the cliff, rnd and the paper's forward Phi on the cliff and on cartpole.

    python benchmarks/novelty_cost.py [--quick] [--summary FILE]
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.keys import stream
from summary import record
from timing import interleaved


def measure(name: str, kind: str, chains: int, reps: int) -> dict:
    model = models.get(name)
    N, sigma = model.defaults["num_episodes"], model.defaults["sigma"]
    thetas = jax.vmap(model.policy.init)(jax.random.split(jax.random.key(5), chains))
    init_keys = jax.random.split(jax.random.key(0), chains)
    algo = cm.cameo(model, curiosity=kind, curiosity_weight=5.0, explore_steps=10**6)
    states = jax.jit(jax.vmap(algo.init))(thetas, init_keys)
    step = jax.jit(algo.step)
    pm = model.algorithm("pm", utility="mean-exp") if name == "cartpole" else model.algorithm("pm")
    pm_states = jax.jit(jax.vmap(pm.init))(thetas, init_keys)
    pm_step = jax.jit(jax.vmap(pm.step))

    def bare_one(key, theta):
        key_proposal, _ = jax.random.split(key)
        key_estimate, _ = jax.random.split(stream(key, "estimate"))  # the kernel's key use
        proposal = theta + sigma * jax.random.normal(key_proposal, theta.shape)
        return cm.rollout(model.env, model.policy, proposal, key_estimate, N).lengths.sum()

    bare = jax.jit(jax.vmap(bare_one))
    keys = lambda r: jax.random.split(jax.random.key(100 + r), chains)  # noqa: E731
    _, info = step(keys(1), states)
    assert int(np.asarray(info.env_steps).sum()) == int(bare(keys(1), thetas).sum()), "same episodes"
    t = interleaved({"step": lambda: step(keys(2), states), "bare": lambda: bare(keys(2), thetas),
                     "pm": lambda: pm_step(keys(2), pm_states)}, reps)  # side by side, one round each
    t_step, t_bare, t_pm = t["step"], t["bare"], t["pm"]
    return dict(model=name, curiosity=kind, chains=chains, episodes=N, step_ms=1e3 * t_step,
                bare_ms=1e3 * t_bare, pm_ms=1e3 * t_pm, step_over_bare=t_step / t_bare, pm_over_bare=t_pm / t_bare)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--summary", default=None, help="append the rows to this JSON-lines file (bench)")
    args = ap.parse_args()
    reps = 5 if args.quick else 15
    cases = [("cliff", "counts"), ("cliff", "rnd"), ("cliff", "forward"), ("cartpole", "rnd"), ("cartpole", "counts")]
    print(f"{'model':>9} {'curiosity':>9} {'step ms':>8} {'bare ms':>8} {'pm ms':>7} {'step/bare':>9} {'pm/bare':>7}")
    for name, kind in cases:
        r = measure(name, kind, 4, reps)
        print(f"{name:>9} {kind:>9} {r['step_ms']:8.2f} {r['bare_ms']:8.2f} {r['pm_ms']:7.2f} "
              f"{r['step_over_bare']:9.2f} {r['pm_over_bare']:7.2f}", flush=True)
        if args.summary:
            goal = {"counts": "<= 1.2x its bare rollouts", "rnd": "<= 2x its bare rollouts"}.get(kind, "")
            record(args.summary, f"CAMEO step, {kind} novelty / bare rollouts ({name}, 4 chains)",
                   r["step_over_bare"], "x", goal)


if __name__ == "__main__":
    main()
