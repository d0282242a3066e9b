"""Soak: a long checkpointed run killed with SIGKILL and resumed several times, against the
same run uninterrupted. Prints the resident memory over time, each kill and resume, and
whether the resumed run's draws, infos and final state are bitwise the uninterrupted run's.

    python benchmarks/soak.py [--steps 100000] [--every 5000] [--kills 4] [--chains 4] [--out DIR]

The sampled chains: exact pseudo-marginal on the gridworld (N = 4), the checkpoints in
OUT/killed and OUT/whole. Memory is the child's VmRSS, read from /proc every 0.5 s; the draws
it keeps grow linearly (positions [chain, draw, 60] float32 plus the per-step infos), so
"flat" means no growth beyond them.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

CHILD = """
import sys, jax, numpy as np, cameo_mcmc as cm
from cameo_mcmc import models
out, steps, every, chains = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
algo = models.get("gridworld").algorithm("pm", num_episodes=4)
r = cm.sample(algo, jax.random.key(3), num_chains=chains, num_steps=steps, progress=False,
              checkpoint=out, checkpoint_every=every)
leaves = jax.tree.leaves((r.positions, r.infos, r.final_state))
np.savez(out + "/final.npz", *[np.asarray(jax.random.key_data(x) if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else x) for x in leaves])
"""


def rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def checkpoint_step(folder: str) -> int:
    import json
    import zipfile

    path = os.path.join(folder, "checkpoint.npz")
    try:
        with np.load(path, allow_pickle=False) as z:
            return int(json.loads(str(z["meta"]))["step"])
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return 0


def run(folder, args, kill_at_steps, log):
    """Run the child until it finishes, SIGKILLing it once its checkpoint passes each of
    ``kill_at_steps``; returns the RSS samples [(t, MB, step)]."""
    samples, t0, pending = [], time.perf_counter(), list(kill_at_steps)
    while True:
        p = subprocess.Popen([sys.executable, "-c", CHILD, folder, str(args.steps), str(args.every), str(args.chains)])
        while p.poll() is None:
            step = checkpoint_step(folder)
            samples.append((time.perf_counter() - t0, rss_mb(p.pid), step))
            if pending and step >= pending[0]:
                os.kill(p.pid, signal.SIGKILL)
                p.wait()
                log(f"  killed at checkpoint step {step} (t = {time.perf_counter() - t0:.0f} s); resuming")
                pending.pop(0)
                break
            time.sleep(0.5)
        else:
            if p.returncode != 0:
                raise SystemExit(f"the run failed with exit status {p.returncode}")
            return samples


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--every", type=int, default=5000)
    ap.add_argument("--kills", type=int, default=4)
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    out = args.out or tempfile.mkdtemp(prefix="cameo-soak-")
    killed, whole = os.path.join(out, "killed"), os.path.join(out, "whole")
    for f in (killed, whole):
        os.makedirs(f, exist_ok=True)
    rng = random.Random(args.seed)
    kill_at = sorted(rng.sample(range(args.every, args.steps, args.every), args.kills))
    print(f"soak: {args.chains} chains x {args.steps:,} steps, checkpoint every {args.every:,}, "
          f"SIGKILL after the checkpoints at steps {kill_at}")
    t = time.perf_counter()
    samples = run(killed, args, kill_at, print)
    t_killed = time.perf_counter() - t
    t = time.perf_counter()
    run(whole, args, [], print)
    t_whole = time.perf_counter() - t
    a, b = np.load(os.path.join(killed, "final.npz")), np.load(os.path.join(whole, "final.npz"))
    same = all(np.array_equal(a[k], b[k]) for k in a.files) and a.files == b.files
    draws_mb = args.chains * args.steps * 60 * 4 / 2**20
    by_step = {}
    for _, mb, step in samples:
        if np.isfinite(mb):
            by_step[step] = max(by_step.get(step, 0.0), mb)
    print("\npeak resident memory (MB) of the killed-and-resumed run while its last checkpoint was at step:")
    marks = sorted(by_step)
    for step in marks[:: max(1, len(marks) // 10)] + ([marks[-1]] if len(marks) % 10 else []):
        print(f"  {step:>8,}  {by_step[step]:7.1f}")
    print(f"the positions alone are {draws_mb:.0f} MB at the end (plus the per-step infos)")
    print(f"wall: killed and resumed {t_killed:.0f} s ({args.kills} kills), uninterrupted {t_whole:.0f} s")
    print(f"bitwise equal to the uninterrupted run (positions, every info field, final state): {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
