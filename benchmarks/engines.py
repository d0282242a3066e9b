"""The episode engines side by side: exact pseudo-marginal chains, lock-step against ``engine="auto"``.

    python benchmarks/engines.py                      # acrobot, cliff, cartpole: 64 chains x 100 steps
    python benchmarks/engines.py --models acrobot --chains 4 64 --engines lockstep auto pool:16 [--summary FILE]

For each model and chain count: ``mcwm(model, refresh_current=False, engine=E)`` at the model's
defaults, ``--steps`` MH steps from the same key on every engine, the engines' runs interleaved
``--repeats`` times (each timed after a compiling run; the median wall time kept). Printed: MH
steps a second, the ratio to lock-step, what ``auto`` resolved to, and the share of chain-steps
whose draws agree with lock-step's (the same MH decision, the position within 1e-5 relative: the
proposal's rounding may differ in its last bit in another batch shape) and the share of chains
whose final stored log-estimates are equal.
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from summary import record


def run(algo, chains: int, steps: int):
    t0 = time.perf_counter()
    r = cm.sample(algo, jax.random.key(3), num_chains=chains, num_steps=steps, progress=False)
    jax.block_until_ready(r.positions)
    return r, time.perf_counter() - t0


def compare(name: str, chains: int, steps: int, engines: list[str], repeats: int, summary: str | None) -> None:
    model = models.get(name)
    algos = {e: cm.mcwm(model, refresh_current=False, engine=e) for e in engines}
    for engine in engines:  # compile every engine's program first
        run(algos[engine], chains, steps)
    walls = {e: [] for e in engines}
    results = {}
    for _ in range(repeats):
        for engine in engines:
            r, wall = run(algos[engine], chains, steps)
            walls[engine].append(wall)
            results[engine] = (r, algos[engine].hyperparameters["engine"])
    base_r, _ = results["lockstep"]
    base = float(np.median(walls["lockstep"]))
    pos0, acc0 = np.asarray(base_r.positions), np.asarray(base_r.infos.is_accepted)
    est0 = np.asarray(base_r.final_state.log_estimate)
    for engine in engines:
        r, resolved = results[engine]
        wall = float(np.median(walls[engine]))
        pos, acc = np.asarray(r.positions), np.asarray(r.infos.is_accepted)
        agree = np.mean((acc == acc0) & np.all(np.abs(pos - pos0) <= 1e-5 * (1 + np.abs(pos0)), axis=-1))
        line = (f"{name:>9} {chains:>4} chains x {steps} steps  {engine:>9} ({resolved:>8}): "
                f"{steps / wall:8.1f} MH steps/s, {base / wall:5.2f}x lock-step, draws agree {agree:.4f}")
        line += f", final estimates equal {np.mean(np.asarray(r.final_state.log_estimate) == est0):.4f}"
        print(line + f"  (walls {', '.join(f'{w:.2f}' for w in walls[engine])} s)", flush=True)
        if engine != "lockstep":
            record(summary, f"exact PM {name} {chains} chains: engine {engine} / lock-step speed", base / wall)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", nargs="+", default=["acrobot", "cliff", "cartpole"])
    ap.add_argument("--chains", nargs="+", type=int, default=[64])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--engines", nargs="+", default=["lockstep", "auto"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--summary", help="append the headline figures to this file (cameo-mcmc bench)")
    args = ap.parse_args(argv)
    if "lockstep" not in args.engines:
        args.engines.insert(0, "lockstep")
    for name in args.models:
        for chains in args.chains:
            compare(name, chains, args.steps, args.engines, args.repeats, args.summary)


if __name__ == "__main__":
    main()
