"""Sample 4 CAMEO chains on the cliff, print the retained policies' returns and path lengths,
and save the samples.

    python examples/cameo_cliff.py [--steps 500] [--out runs/cameo-cliff]
"""

import argparse
import os

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import diagnostics as dg
from cameo_mcmc import models


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/cameo-cliff")
    args = ap.parse_args(argv)

    model = models.get("cliff")
    result = cm.sample(cm.cameo(model), jax.random.key(args.seed), num_chains=args.chains,
                       num_steps=args.steps)
    idata = dg.to_inference_data(result, model, seed=args.seed)
    path = dg.save(idata, os.path.join(args.out, "samples.nc"))

    kept = dg.retained(result.positions, result.infos.is_accepted, burn_in=0.5, max_policies=50)
    print(f"{len(kept)} retained policies (accepted points, second half of the chains)")
    if len(kept):
        returns = jax.vmap(lambda th, k: model.evaluate(th, k, 20))(
            jax.numpy.asarray(kept), jax.random.split(jax.random.key(1), len(kept)))
        paths = dg.greedy_paths(model.env, model.policy, kept)
        print(f"{'policy':>6} {'mean return':>11} {'solved':>6} {'greedy path length':>18} {'ends at':>7}")
        for i, (r, p) in enumerate(zip(np.asarray(returns), paths)):
            end = "goal" if p[-1] == model.env.goal else ("cliff" if p[-1] in model.env.hazards else str(p[-1]))
            print(f"{i:6d} {r.mean():11.2f} {'yes' if model.solved(r) else 'no':>6} {len(p) - 1:18d} {end:>7}")
    print(f"samples saved to {path}")
    return idata


if __name__ == "__main__":
    main()
