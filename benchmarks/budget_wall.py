"""CAMEO against MCwM at one env-step budget: where the wall time of ``cameo-mcmc compare`` goes.

    python benchmarks/budget_wall.py [--model cliff] [--seeds 0] [--chains 4]

For each kernel, the command line's own budget run (``cli.common.sample_at_budget``, the default
budget of ``compare``, the compiled programs from the command line's compilation cache): wall
time of the sampling (what ``compare`` prints as ``wall_s``), MH steps, env steps, env steps a
millisecond of sampling, and the mean and batch-longest episode length of fresh episodes at
about 40 retained points of the second half (what a step's lock-step rollout pays for).
Run it twice: the first run after a change of a kernel compiles its program afresh.
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.cli import compilation_cache
from cameo_mcmc.cli.common import build_algorithm, sample_at_budget
from cameo_mcmc.cli.results import default_budget


def lengths(model, thetas: np.ndarray, episodes: int, key) -> tuple[float, float]:
    """(mean, longest) episode length of ``episodes`` fresh episodes of each chain's theta."""
    keys = jax.random.split(key, thetas.shape[0])
    traj = jax.vmap(lambda th, k: cm.rollout(model.env, model.policy, th, k, episodes))(thetas, keys)
    length = np.asarray(traj.lengths)
    return float(length.mean()), float(length.max())


def measure(model, kernel: str, chains: int, seed: int) -> dict:
    budget = default_budget(model, chains)
    idata = sample_at_budget(build_algorithm(model, kernel, {}), model, chains, seed, budget, False)
    theta = np.asarray(idata.posterior["theta"])  # [chain, draw, param]
    attrs = idata.posterior.attrs
    wall, steps = float(attrs["wall_time_s"]), int(attrs["num_steps"])
    env = int(idata.sample_stats["env_steps"].values.sum()) + int(attrs.get("adaptation_env_steps", 0))
    n = model.defaults["num_episodes"] * (2 if kernel == "mcwm" else 1)  # episodes a step simulates
    draws = range(theta.shape[1] // 2, theta.shape[1], max(1, theta.shape[1] // 80))
    ls = np.array([lengths(model, theta[:, d], n, jax.random.key(d)) for d in draws])
    return dict(kernel=kernel, wall_s=wall, mh_steps=steps, env_steps=env,
                env_steps_per_ms=env / max(wall, 1e-9) / 1e3, mean_length=ls[:, 0].mean(),
                longest=ls[:, 1].mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="cliff")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--chains", type=int, default=4)
    args = ap.parse_args()
    compilation_cache()
    model = models.get(args.model)
    print(f"{'seed':>4} {'kernel':>6} {'wall s':>7} {'MH steps':>8} {'env steps':>10} {'env/ms':>7} "
          f"{'mean len':>8} {'longest':>7} {'ratio':>6}")
    for seed in args.seeds:
        rows = [measure(model, k, args.chains, seed) for k in ("cameo", "mcwm")]
        for r in rows:
            print(f"{seed:>4} {r['kernel']:>6} {r['wall_s']:7.2f} {r['mh_steps']:8d} {r['env_steps']:10d} "
                  f"{r['env_steps_per_ms']:7.0f} {r['mean_length']:8.1f} {r['longest']:7.1f} "
                  f"{rows[0]['wall_s'] / rows[1]['wall_s'] if r is rows[0] else float('nan'):6.2f}", flush=True)


if __name__ == "__main__":
    main()
