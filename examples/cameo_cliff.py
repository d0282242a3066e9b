"""Sample 4 CAMEO chains on the cliff, print the retained policies' returns and path lengths,
and save the samples.

    python examples/cameo_cliff.py [--steps 8000] [--out runs/cameo-cliff]

CAMEO here is the default preset's: one visit-count novelty shared by the chains, on for the
first quarter of the run (the exploration phase, ArviZ's warmup groups) and then annealed off,
so the retained draws are exact pseudo-marginal draws of p(theta) E[exp(G / T)].
"""

import argparse
import os

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import diagnostics as dg
from cameo_mcmc import models
from cameo_mcmc.diagnostics.report import chain_finals


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=None, help="default: the model's K (8000)")
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/cameo-cliff")
    args = ap.parse_args(argv)

    model = models.get("cliff")
    steps = args.steps or model.defaults["num_steps"]
    explore = model.defaults["novelty"]["explore_steps"] * steps // model.defaults["num_steps"]
    result = cm.sample(cm.cameo(model, explore_steps=explore), jax.random.key(args.seed), num_chains=args.chains,
                       num_steps=steps)
    idata = dg.to_inference_data(result, model, seed=args.seed)
    path = dg.save(idata, os.path.join(args.out, "samples.nc"))

    # the retained draws: the posterior group, after the exploration phase
    kept = dg.retained(idata.posterior["theta"].values, idata.sample_stats["is_accepted"].values, burn_in=0.0,
                       max_policies=50)
    print(f"{len(kept)} retained policies (accepted points after the exploration phase of {explore} steps)")
    if len(kept):
        returns = jax.vmap(lambda th, k: model.evaluate(th, k, 20))(
            jax.numpy.asarray(kept), jax.random.split(jax.random.key(1), len(kept)))
        paths = dg.greedy_paths(model.env, model.policy, kept)
        print(f"{'policy':>6} {'mean return':>11} {'solved':>6} {'greedy path length':>18} {'ends at':>7}")
        for i, (r, p) in enumerate(zip(np.asarray(returns), paths)):
            end = "goal" if p[-1] == model.env.goal else ("cliff" if p[-1] in model.env.hazards else str(p[-1]))
            print(f"{i:6d} {r.mean():11.2f} {'yes' if model.solved(r) else 'no':>6} {len(p) - 1:18d} {end:>7}")
    finals = chain_finals(idata, model, seed=args.seed)
    print("final policy of each chain on 100 fresh episodes:")
    print(finals[["mean_return", "solved_in_mean", "goal_rate", "greedy_path"]].to_string())
    print(f"samples saved to {path}")
    return idata


if __name__ == "__main__":
    main()
