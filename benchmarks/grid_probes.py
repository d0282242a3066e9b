"""The probes behind the grids' defaults (models/__init__.py cites their figures).

Each probe samples 8 chains on a tuning seed (0-3, never the study's) and scores every final
policy on 100 fresh episodes (solved in mean at the model's threshold):

    python benchmarks/grid_probes.py sweep SPEC.json   # a list of {"name", "kernel", "steps",
                                                        #  "chains", "seed", "env_kw", ...hyper}
    python benchmarks/grid_probes.py long               # solved chains against K (exact PM, cliff)
    python benchmarks/grid_probes.py plateau            # greedy paths and |theta| along PM chains

A spec's "prior" defaults to the model's preset ("flat" on the grids' default preset).
"""

from __future__ import annotations

import json
import sys
import time

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics.behaviour import final_policies, greedy_paths


def run(name, kernel, steps, chains, seed, env_kw=None, prior=None, **hyper):
    m = models.get(name, prior=prior, **(env_kw or {}))
    algo = m.algorithm(kernel, **hyper)
    t = time.time()
    r = cm.sample(algo, jax.random.key(seed), num_chains=chains, num_steps=steps, progress=False)
    f = final_policies(m, np.asarray(r.final_state.position), jax.random.key(999), 100)
    return dict(solved=int(f["solved_in_mean"].sum()), chains=chains, means=np.round(f["mean_return"], 1).tolist(),
                acc=round(float(np.asarray(r.infos.is_accepted).mean()), 3), wall=round(time.time() - t, 1))


def long(seeds=(1, 2, 3), ks=(2000, 4000, 8000, 16000)):
    m = models.get("cliff")
    algo = cm.mcwm(m, refresh_current=False)
    for seed in seeds:
        r = cm.sample(algo, jax.random.key(seed), num_chains=8, num_steps=max(ks), progress=False)
        pos = np.asarray(r.positions)
        got = [(k, int(final_policies(m, pos[:, k - 1], jax.random.key(5), 100)["solved_in_mean"].sum())) for k in ks]
        print(f"seed {seed}: solved chains at K {got}", flush=True)


def plateau(seed=1, at=(0, 50, 200, 1000, 1999)):
    m = models.get("cliff")
    r = cm.sample(cm.mcwm(m, refresh_current=False), jax.random.key(seed), num_chains=8,
                  num_steps=max(at) + 1, progress=False)
    pos = np.asarray(r.positions)
    for c in range(8):
        for k in at:
            ret = float(m.evaluate(pos[c, k], jax.random.key(5), 20).mean())
            path = greedy_paths(m.env, m.policy, pos[c, k][None])[0]
            print(f"chain {c} step {k}: mean return {ret:.1f}, |theta| {np.linalg.norm(pos[c, k]):.1f}, "
                  f"greedy path {path[:16]}", flush=True)


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "long"
    if what == "sweep":
        for spec in json.load(open(sys.argv[2])):
            print(json.dumps(spec), "->", json.dumps(run(**spec)), flush=True)
    elif what == "long":
        long()
    elif what == "plateau":
        plateau()
    else:
        raise SystemExit(f"unknown probe {what!r}: sweep SPEC.json, long or plateau")
