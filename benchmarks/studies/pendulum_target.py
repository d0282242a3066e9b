"""Pendulum-v1: does the exact chain's target keep a swing-up policy, and from where can a chain reach one?

    python benchmarks/pendulum_target.py --temperature 50 --prior normal:1              # the default's target
    python benchmarks/pendulum_target.py --temperature 5 --episodes 20 --correlation 0.99 --sigma 0.05 \
        --steps 3000 --prior flat
    python benchmarks/pendulum_target.py --start per-chain --es-budget 6000000 --temperature 5 --episodes 20 \
        --correlation 0.99 --sigma 0.05 --steps 1500 --prior normal:10 --seed 11

``--start shared`` (default): one evosax OpenES run (``benchmarks/peers.py``, seed ``--es-seed``,
``--es-budget`` env steps) gives a swing-up policy, and 4 chains of the exact correlated
pseudo-marginal kernel (exp-mean utility) start at it. ``--start per-chain``: each chain starts
at its own OpenES run's result (seeds 100 * seed + chain). Printed: the starts' and the final
policies' mean-action and stochastic returns on 100 fresh episodes, the acceptance rate, the
final policies' behaviours. docs/continuous.md has the figures and what they say.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics.behaviour import continuous_behaviour, final_policies

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # benchmarks/: peers


def _scores(model, thetas, seed):
    f = final_policies(model, np.asarray(thetas), jax.random.key(10**6 + seed), 100)
    return f["mean_action_return"].to_numpy(), f["mean_return"].to_numpy()


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--start", choices=("shared", "per-chain"), default="shared")
    ap.add_argument("--es-budget", type=int, default=12_000_000, help="env steps of each OpenES run")
    ap.add_argument("--es-seed", type=int, default=31)
    ap.add_argument("--seed", type=int, default=11, help="the chains' key")
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--temperature", type=float, default=50.0)
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--correlation", type=float, default=0.9)
    ap.add_argument("--sigma", type=float, default=0.1)
    ap.add_argument("--steps", type=int, default=12000)
    ap.add_argument("--prior", default="normal:1")
    args = ap.parse_args(argv)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from peers import run as es_run

    model = models.get("pendulum", prior=args.prior)
    t0 = time.perf_counter()
    seeds = [args.es_seed] if args.start == "shared" else [100 * args.seed + c for c in range(args.chains)]
    found = [np.asarray(es_run(model, "OpenES", s, args.es_budget, 5, 5, 0.3)["theta"]) for s in seeds]
    starts = np.stack(found if args.start == "per-chain" else found * args.chains)
    start_mean, start_stoch = _scores(model, starts, args.seed)
    es_s = time.perf_counter() - t0
    model.defaults.update(temperature=args.temperature, num_episodes=args.episodes, correlation=args.correlation,
                          sigma=args.sigma)
    result = cm.sample(model.algorithm("pm"), jax.random.key(args.seed), num_chains=args.chains,
                       num_steps=args.steps, initial_positions=jnp.asarray(starts), progress=False)
    final = np.asarray(result.final_state.position)
    mean, stoch = _scores(model, final, args.seed)
    acc = float(np.mean(np.asarray(result.infos.is_accepted)))
    env = int(np.asarray(result.infos.env_steps).sum()) // args.chains
    print(f"pendulum: exact correlated PM (exp-mean) T = {args.temperature}, N = {args.episodes}, "
          f"rho = {args.correlation}, sigma = {args.sigma}, prior {args.prior}, {args.chains} chains x {args.steps} "
          f"steps ({env:,} env steps a chain), from {args.start} OpenES start(s) of {args.es_budget:,} env steps")
    print(f"  starts, mean action: {np.round(start_mean, 1)} (stochastic {np.round(start_stoch, 1)}), norm "
          f"{np.round(np.linalg.norm(starts, axis=1), 1)}; OpenES {es_s:.0f} s")
    print(f"  final,  mean action: {np.round(mean, 1)} (stochastic {np.round(stoch, 1)}); mean {mean.mean():.1f}; "
          f"solved (>= -200) {int((mean >= -200).sum())}/{len(mean)}; acceptance {acc:.4f}; "
          f"behaviours {' '.join(continuous_behaviour(model, final))}; chain {time.perf_counter() - t0 - es_s:.0f} s")
    return dict(start=start_mean, final=mean, acceptance=acc)


if __name__ == "__main__":
    main()
