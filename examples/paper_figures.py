"""Regenerate the paper's Figs. 1-5 from fresh runs into a folder.

    python examples/paper_figures.py [--out runs/figures] [--chains 4]

Fig. 1: MCwM on cartpole and acrobot, return of every new theta and count of retained theta.
Fig. 2: cosine similarity of the retained theta of those runs.
Fig. 3: CAMEO on cliff and gridworld, return, prediction error and retained count.
Fig. 4: cosine similarity of CAMEO's retained theta.
Fig. 5: state-visitation frequency over (up to) 100 retained CAMEO policies on the grids.
"""

import argparse
import os

import jax

import cameo_mcmc as cm
from cameo_mcmc import diagnostics as dg
from cameo_mcmc import models
from cameo_mcmc.diagnostics import plots


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="runs/figures")
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--steps", type=int, default=None, help="override every model's default K")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    written = []
    plan = [(1, "cartpole", "mcwm"), (1, "acrobot", "mcwm"), (3, "cliff", "cameo"), (3, "gridworld", "cameo")]
    for fig_no, name, kernel in plan:
        # Fig. 1 is the paper's MCwM (its N, T and K: the paper preset); Fig. 3 CAMEO on our grids
        model = models.get(name, preset="paper" if kernel == "mcwm" else "default")
        algo = cm.mcwm(model) if kernel == "mcwm" else cm.cameo(model)
        steps = args.steps or model.defaults["num_steps"]
        res = cm.sample(algo, jax.random.key(args.seed), num_chains=args.chains, num_steps=steps,
                        progress=False)
        idata = dg.to_inference_data(res, model, seed=args.seed)
        base = os.path.join(args.out, f"fig{fig_no}_{name}")
        plots.chain_curves(idata).savefig(base + ".png", dpi=100)
        written.append(base + ".png")
        kept = dg.retained(res.positions, res.infos.is_accepted, burn_in=0.0, max_policies=100)
        if len(kept) > 1:
            path = os.path.join(args.out, f"fig{fig_no + 1}_{name}_cosine.png")
            plots.cosine_heatmap(dg.cosine_similarity(kept)).savefig(path, dpi=100)
            written.append(path)
        if kernel == "cameo" and len(kept):
            from cameo_mcmc.diagnostics.behaviour import evaluate_policies

            b = evaluate_policies(model, kept, jax.random.key(1), 20)
            path = os.path.join(args.out, f"fig5_{name}_visitation.png")
            plots.visitation_heatmap(model.env, b.visits, len(kept)).savefig(path, dpi=100)
            written.append(path)
    for p in written:
        print(p)
    return written


if __name__ == "__main__":
    main()
