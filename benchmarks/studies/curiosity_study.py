"""CAMEO's curiosity on the sparse grids: the main job's setting over seeds, kernel by kernel.

    python benchmarks/curiosity_study.py cliff --seeds 11 12 13 14 --configs pm counts:5:4000

Each config is ``pm``, ``mcwm`` or ``KIND:W:E[:A][:per-chain]`` (CAMEO with the novelty estimator
KIND = counts, rnd or forward, weight W, exploration phase of E steps, linear anneal over its last
A; ``per-chain``: one estimator per chain instead of one shared; ``NAME=VALUE``: an option of the
estimator, e.g. ``rnd:1:250:train_steps=5:bonus_rows=256``),
``paper`` (the paper preset's CAMEO: per-chain Phi inside R, always on). One run per seed and
config: ``--chains`` chains x the model's K steps from ``jax.random.key(seed)``. Per run: chains
whose final policy solves the task in mean on 100 fresh episodes, chains whose final greedy path
reaches the goal, chains on the -100 plateau (final mean return <= -99), R-hat of mean_return
over the retained draws, distinct goal paths and their edge/safe split among the retained
policies (``behaviour_summary``), env steps, wall time (compilation included).
"""

from __future__ import annotations

import argparse
import json
import time

import arviz as az
import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.kernels.base import core
from cameo_mcmc.diagnostics import to_inference_data
from cameo_mcmc.diagnostics.report import behaviour_summary, chain_finals


def algorithm(model, config: str, steps: int):
    if config in ("pm", "mcwm"):
        return model.algorithm(config), steps
    if config == "paper":
        paper = models.get(model.name, preset="paper")
        return paper.algorithm("cameo"), steps
    kind, w, e, *rest = config.split(":")
    per_chain = "per-chain" in rest
    options = {k: float(v) if "." in v or "e-" in v else int(v) for k, v in (x.split("=") for x in rest if "=" in x)}
    a = [x for x in rest if x != "per-chain" and "=" not in x]
    return model.algorithm("cameo", curiosity=kind, curiosity_weight=float(w), explore_steps=int(e),
                           anneal_steps=int(a[0]) if a else 0, shared=not per_chain,
                           curiosity_options=options), steps


def run(model, config: str, seed: int, chains: int, steps: int) -> dict:
    algo, steps = algorithm(model, config, steps)
    t = time.perf_counter()
    result = cm.sample(algo, jax.random.key(seed), num_chains=chains, num_steps=steps, progress=False)
    wall = time.perf_counter() - t
    idata = to_inference_data(result, model, seed=seed)
    finals = chain_finals(idata, model, seed=seed)
    s = behaviour_summary(idata, model, seed=seed)
    rhat = float(az.rhat(idata.posterior[["mean_return"]])["mean_return"])
    steps_all = int(np.asarray(core(result.infos).env_steps, np.int64).sum())
    return dict(config=config, seed=seed, solved=int(finals["solved_in_mean"].sum()),
                goal=int((finals["greedy_moves"] >= 0).sum()) if "greedy_moves" in finals else -1,
                plateau=int((finals["mean_return"] <= -99).sum()), rhat=round(rhat, 3),
                goal_paths=s.get("distinct_goal_paths", -1), edge=s.get("path_risk", {}).get("edge", -1),
                safe=s.get("path_risk", {}).get("safe", -1), solved_late=round(s.get("solved_fraction", 0.0), 3),
                env_steps=steps_all, wall_s=round(wall, 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("--seeds", type=int, nargs="+", default=[11, 12, 13, 14])
    ap.add_argument("--configs", nargs="+", default=["pm", "counts:5:4000"])
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--preset", default="default")
    args = ap.parse_args()
    model = models.get(args.model, preset=args.preset)
    steps = args.steps or model.defaults["num_steps"]
    rows = []
    for config in args.configs:
        for seed in args.seeds:
            row = run(model, config, seed, args.chains, steps)
            rows.append(row)
            print(json.dumps(row), flush=True)
    for config in args.configs:
        mine = [r for r in rows if r["config"] == config]
        n = args.chains * len(mine)
        print(f"{config}: solved {sum(r['solved'] for r in mine)}/{n}, goal {sum(r['goal'] for r in mine)}/{n}, "
              f"plateau {sum(r['plateau'] for r in mine)}, runs >= 3/4 solved "
              f"{sum(r['solved'] >= 3 * args.chains / 4 for r in mine)}/{len(mine)}, runs all at goal "
              f"{sum(r['goal'] == args.chains for r in mine)}/{len(mine)}, R-hat <= 1.1 in "
              f"{sum(r['rhat'] <= 1.1 for r in mine)}/{len(mine)}, median wall {np.median([r['wall_s'] for r in mine])} s")


if __name__ == "__main__":
    main()
