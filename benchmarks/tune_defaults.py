"""Measure MCwM's outcome over a grid of (sigma, temperature) for a model's default budget.

    python benchmarks/tune_defaults.py cartpole [--chains 8] [--sigmas 0.1 0.25 0.5] [--temps 1 3 10 30]

Prints, per setting: acceptance rate, mean return of the final policies over 100 fresh
episodes each, and the fraction of chains whose final policy solves the task. This is the
measurement behind the defaults in ``models/__init__.py``.
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", choices=models.NAMES)
    ap.add_argument("--kernel", default="mcwm", choices=["mcwm", "pm", "cameo"])
    ap.add_argument("--mus", type=float, nargs="+", default=[None], help="CAMEO's mu values")
    ap.add_argument("--evaluation", default="rollout", choices=["rollout", "bootstrap", "td"])
    ap.add_argument("--obs", default=None, choices=["onehot", "coords"], help="grid observations")
    ap.add_argument("--chains", type=int, default=8)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--sigmas", type=float, nargs="+", default=[0.1, 0.25, 0.5])
    ap.add_argument("--temps", type=float, nargs="+", default=[1.0, 3.0, 10.0, 30.0])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    model = models.get(args.model, **({"obs": args.obs} if args.obs else {}))
    steps = args.steps or model.defaults["num_steps"]
    print(f"{args.kernel} on {args.model}: {args.chains} chains x {steps} steps, N = 20")
    print(f"{'sigma':>6} {'T':>6} {'mu':>5} {'accept':>7} {'final return':>12} {'solved':>7} "
          f"{'retained solved':>15} {'s':>5}")
    settings = [(s, t, m) for s in args.sigmas for t in args.temps for m in args.mus]
    for sigma, T, mu in settings:
        if args.kernel == "cameo":
            extra = {} if mu is None else {"mu": mu}
            alg = cm.cameo(model, sigma=sigma, temperature=T, evaluation=args.evaluation, **extra)
        else:
            alg = cm.mcwm(model, sigma=sigma, temperature=T, refresh_current=args.kernel == "mcwm")
        if True:
            t0 = time.perf_counter()
            res = cm.sample(alg, jax.random.key(args.seed), num_chains=args.chains, num_steps=steps,
                            progress=False)
            keys = jax.random.split(jax.random.key(args.seed + 1), args.chains)
            ret = jax.vmap(lambda th, k: model.evaluate(th, k, 100))(res.final_state.position, keys)
            # Retained policies: the accepted points of the second half of each chain.
            half = steps // 2
            acc = np.asarray(res.infos.is_accepted)[:, half:]
            kept = np.asarray(res.positions)[:, half:][acc]
            if len(kept) > 200:
                kept = kept[np.linspace(0, len(kept) - 1, 200).astype(int)]
            if len(kept):
                rk = jax.vmap(lambda th, k: model.evaluate(th, k, 20))(
                    jax.numpy.asarray(kept), jax.random.split(jax.random.key(7), len(kept)))
                kept_solved = f"{float(np.mean(model.solved(rk))):.2f} of {len(kept)}"
            else:
                kept_solved = "none"
            print(f"{sigma:6.2f} {T:6.1f} {mu if mu is not None else '-':>5} "
                  f"{float(np.mean(res.infos.is_accepted)):7.3f} "
                  f"{float(np.mean(ret)):12.1f} {float(np.mean(model.solved(ret))):7.2f} "
                  f"{kept_solved:>15} {time.perf_counter() - t0:5.1f}", flush=True)


if __name__ == "__main__":
    main()
