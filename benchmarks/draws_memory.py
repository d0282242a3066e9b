"""Resident memory of a long run: draws kept in memory against draws on disk, segment by segment.

    python benchmarks/draws_memory.py --steps 100000 --segment 5000 --chains 64 --dim 50
    python benchmarks/draws_memory.py --model cliff --steps 2000 --segment 200 --chains 64

Each configuration runs in a fresh process (``--mode``) and prints its RSS (``/proc/self/statm``)
after every segment. ``disk``: ``sample(..., draws_to=DrawFolder(tmp))``, each segment's draws
written to an ArviZ NetCDF file and dropped. ``memory``: the same segments through a sink that
keeps them, as ``sample`` keeps its draws without a sink. The target without ``--model`` is a
generic exact pseudo-marginal chain on a noisy N(0, I_dim) (cheap steps, so 100k steps run in
minutes and the draws are what fills the memory); with ``--model`` the model's MCwM kernel.
The figure: the RSS growth from the first segment's end to the last's.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def run(args) -> None:
    import jax
    import jax.numpy as jnp
    import numpy as np

    import cameo_mcmc as cm
    from cameo_mcmc import diagnostics, models

    if args.model:
        model = models.get(args.model)
        algo, init = cm.mcwm(model), None
    else:
        model = None
        algo = cm.pseudo_marginal(lambda k, x: -0.5 * jnp.sum(x**2) + 0.1 * jax.random.normal(k), 0.3)
        init = jnp.zeros((args.chains, args.dim))
    rss = []

    class Keep:  # what sample does without a sink: every segment's draws stay in host memory
        segment_steps, kept = args.segment, []

        def resume(self, done, identity):
            pass

        def write(self, start, positions, infos, evaluations, metadata):
            self.kept.append(jax.tree.map(np.asarray, (positions, infos, evaluations)))
            rss.append(rss_mb())

    with tempfile.TemporaryDirectory() as tmp:
        if args.mode == "disk":
            sink = diagnostics.DrawFolder(os.path.join(tmp, "draws"), model, segment_steps=args.segment)
            inner = sink.write

            def write(*a):
                out = inner(*a)
                rss.append(rss_mb())
                return out

            sink.write = write
        else:
            sink = Keep()
        cm.sample(algo, jax.random.key(0), num_chains=args.chains, num_steps=args.steps, progress=False,
                  initial_positions=init, draws_to=sink)
        on_disk = sum(os.path.getsize(os.path.join(tmp, "draws", f)) for f in os.listdir(os.path.join(tmp, "draws"))) \
            if args.mode == "disk" else 0
    growth = (rss[-1] - rss[0]) / rss[0]
    print(f"{args.mode:>6}: RSS after segment 1 {rss[0]:8.0f} MB, after segment {len(rss)} {rss[-1]:8.0f} MB "
          f"(growth {100 * growth:+.1f} %, max {max(rss):.0f} MB); on disk {on_disk / 2**20:.0f} MB", flush=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--segment", type=int, default=5000)
    ap.add_argument("--chains", type=int, default=64)
    ap.add_argument("--dim", type=int, default=50)
    ap.add_argument("--model", default=None)
    ap.add_argument("--mode", choices=["disk", "memory"], default=None, help="one configuration (in this process)")
    args = ap.parse_args(argv)
    if args.mode:
        return run(args)
    what = f"model {args.model}, MCwM" if args.model else f"noisy N(0, I_{args.dim}), exact PM"
    print(f"{args.chains} chains x {args.steps} steps in segments of {args.segment} ({what})", flush=True)
    for mode in ("disk", "memory"):
        subprocess.run([sys.executable, __file__, *(argv or sys.argv[1:]), "--mode", mode], check=True)


if __name__ == "__main__":
    main()
