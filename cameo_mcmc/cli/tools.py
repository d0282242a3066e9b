"""``cameo-mcmc demo``, ``bench`` and ``reproduce``."""

from __future__ import annotations

import argparse
import os
import sys
import time

import jax

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.episodes.gaussian_policy import default_policy
from cameo_mcmc.study.reproduce import GROUPS, reproduce

from .common import CLIError


def demo_command(args: argparse.Namespace) -> int:
    import jax
    import numpy as np

    print(f"Random policies (theta ~ N(0, I)), {args.chains} x {args.episodes} episodes per env, "
          f"jax {jax.__version__} on {jax.devices()[0].platform}")
    header = f"{'env':22} {'episodes':>8} {'mean return':>12} {'mean length':>12} {'env-steps/s':>12}"
    print(header)
    print("-" * len(header))
    for name in cm.envs.NAMES:
        env = cm.envs.make(name)
        policy = default_policy(env)
        thetas = jax.vmap(policy.init)(jax.random.split(jax.random.key(args.seed), args.chains))
        run = jax.jit(jax.vmap(lambda th, k: cm.rollout(env, policy, th, k, args.episodes)))
        keys = jax.random.split(jax.random.key(args.seed + 1), args.chains)
        jax.block_until_ready(run(thetas, keys))  # compile
        t0 = time.perf_counter()
        tr = jax.block_until_ready(run(thetas, keys))
        dt = time.perf_counter() - t0
        steps = int(tr.mask.sum())
        print(f"{name:22} {args.chains * args.episodes:8d} {float(np.mean(tr.returns())):12.2f} "
              f"{steps / (args.chains * args.episodes):12.1f} {steps / dt:12.3g}")
    return 0


def bench_command(args: argparse.Namespace) -> int:
    import subprocess
    import tempfile

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the checkout
    names = ("rollouts.py", "mh_step.py", "move_cost.py", "novelty_cost.py", "devices.py", "throughput.py",
             "pool.py", "correlated_pm.py")
    scripts = [os.path.join(root, "benchmarks", f) for f in names]
    if not all(os.path.exists(p) for p in scripts):
        raise CLIError("the benchmarks/ folder is not next to the package (run from a source checkout)")
    with tempfile.TemporaryDirectory() as tmp:
        summary = os.path.join(tmp, "summary.jsonl")
        for p in scripts:
            print(f"== {os.path.relpath(p, root)}", flush=True)
            extra = ["--summary", summary] if not p.endswith("correlated_pm.py") else []
            rc = subprocess.call([sys.executable, p] + (["--quick"] if args.quick else []) + extra)
            if rc:
                return rc
        print(f"\n== summary: one run, jax {jax.__version__}, backend {jax.default_backend()} "
              f"({jax.devices()[0].device_kind}), {os.cpu_count()} CPU cores (the 'over 2 devices' "
              f"and '1 device / 2 devices' rows split this host into 2 XLA devices)")
        return subprocess.call([sys.executable, os.path.join(root, "benchmarks", "summary.py"), summary])
    return 0


def reproduce_command(args: argparse.Namespace) -> int:
    names = tuple(args.models or models.NAMES)
    for n in names:
        if n not in models.NAMES:
            raise CLIError(f"unknown model {n!r}; choose from {', '.join(models.NAMES)}")
    groups = tuple(args.groups or GROUPS)
    for g in groups:
        if g not in GROUPS:
            raise CLIError(f"unknown group {g!r}; choose from {', '.join(GROUPS)}")
    out = args.out or os.path.join("runs", "reproduction-quick" if args.quick else "reproduction")
    if os.path.exists(out) and not os.path.isdir(out):
        raise CLIError(f"--out {out} exists and is not a folder")
    import shlex

    command = "cameo-mcmc " + shlex.join(args.argv)
    paths = reproduce(out, quick=args.quick, seed=args.seed, models_=names, groups=groups,
                      command=command, progress=not args.no_progress)
    with open(paths["reproduction.md"]) as f:
        text = f.read()
    print(text[text.index("## The paper's claims"):text.index("## All variants")].strip())
    print(f"wrote {paths['reproduction.md']} and {paths['reproduction.html']}")
    return 0
