"""The share of the cliff's edge path among the retained draws: the main job against a long run.

    python benchmarks/path_shares.py --ref-chains 32 --ref-steps 16000 --seeds 31 32 33 34 35 36 37 38

Every retained draw (the exact phase, thinned every ``--thin`` steps) is classified by its
greedy path: the edge path (next to the cliff), a safe path (reaches the goal away from it), or
none (no goal). The reference: one long run of the default kernel (``model.algorithm()``,
``--ref-chains`` chains x ``--ref-steps`` steps: 8 x 2 = 16 times the main job's budget by
default; its exploration fitted to its length). Its MCSE is the spread of the per-chain shares
over the chains. The main job: 4 chains x the model's K per seed, pooled over seeds. Printed:
each share with its MCSE, the z of their difference, and how the per-chain shares spread (a
chain that never changes path has a share of 0 or 1).
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import diagnostics, models
from cameo_mcmc.diagnostics import behaviour as bh


def shares(model, idata, thin: int) -> np.ndarray:
    """[chain, 3]: the share of the retained draws on the edge path, on a safe path, on none."""
    theta = np.asarray(idata.posterior["theta"].values, np.float32)[:, ::thin]
    C, K, D = theta.shape
    paths = bh.greedy_paths(model.env, model.policy, theta.reshape(C * K, D))
    kind = np.array(bh.path_kinds(model.env, paths)).reshape(C, K)
    return np.stack([(kind == k).mean(1) for k in ("edge", "safe", "none")], axis=1)


def summary(per_chain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return per_chain.mean(0), per_chain.std(0, ddof=1) / np.sqrt(len(per_chain))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ref-chains", type=int, default=32)
    ap.add_argument("--ref-steps", type=int, default=16000)
    ap.add_argument("--ref-seed", type=int, default=100)
    ap.add_argument("--seeds", nargs="+", type=int, default=[31, 32, 33, 34, 35, 36, 37, 38])
    ap.add_argument("--thin", type=int, default=25)
    ap.add_argument("--prior", default=None, help="default: the model's")
    args = ap.parse_args(argv)
    model = models.get("cliff", prior=args.prior)
    t0 = time.perf_counter()
    ref = cm.sample(model.algorithm(), jax.random.key(args.ref_seed), num_chains=args.ref_chains,
                    num_steps=args.ref_steps, progress=False)
    ref_idata = diagnostics.to_inference_data(ref, model)
    ref_env = int(ref_idata.sample_stats["env_steps"].values.sum())
    r = shares(model, ref_idata, args.thin)
    print(f"reference: {args.ref_chains} chains x {args.ref_steps} steps, {ref_env:,} env steps, "
          f"{time.perf_counter() - t0:.0f} s; prior {model.prior}", flush=True)
    main_shares, main_env = [], 0
    for seed in args.seeds:
        run = cm.sample(model.algorithm(), jax.random.key(seed), num_chains=4, num_steps=model.defaults["num_steps"],
                        progress=False)
        idata = diagnostics.to_inference_data(run, model, seed=seed)
        main_env += int(idata.sample_stats["env_steps"].values.sum())
        s = shares(model, idata, args.thin)
        main_shares.append(s)
        print(f"  seed {seed}: per-chain edge shares {np.round(s[:, 0], 2).tolist()}", flush=True)
    m = np.concatenate(main_shares)
    (rm, rs), (mm, ms) = summary(r), summary(m)
    print(f"main job: {len(args.seeds)} seeds x 4 chains, {main_env // len(args.seeds):,} env steps a run "
          f"(the reference: {ref_env / (main_env / len(args.seeds)):.1f} runs' worth)", flush=True)
    for j, name in enumerate(("edge", "safe", "none")):
        z = (mm[j] - rm[j]) / np.sqrt(ms[j] ** 2 + rs[j] ** 2) if ms[j] + rs[j] > 0 else 0.0
        print(f"  {name:>4}: reference {rm[j]:.3f} +- {rs[j]:.3f}, main job {mm[j]:.3f} +- {ms[j]:.3f}, z {z:+.2f}",
              flush=True)
    for label, x in (("reference", r), ("main job", m)):
        e = x[:, 0]
        print(f"  {label}: chains always on the edge {int((e == 1).sum())}, never {int((e == 0).sum())}, "
              f"mixed {int(((e > 0) & (e < 1)).sum())} of {len(e)}", flush=True)


if __name__ == "__main__":
    main()
