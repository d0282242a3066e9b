"""Chains on one device against chains sharded over all devices, side by side in one run.

On a CPU-only machine the host is split into ``--host-devices`` XLA devices
(``--xla_force_host_platform_device_count``, set here before JAX starts); on a GPU machine the
real devices are used. For each size: ``cameo_mcmc.sample`` of the model's MCwM kernel
(compiled first, then timed, median of ``--reps``), ``devices=jax.devices()[:1]`` against the
default (all devices), and the ratio. Also prints the backend and device count.

    python benchmarks/devices.py [--quick] [--chains 16] [--host-devices 2] [--model cartpole]
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--chains", type=int, nargs="+", default=[16])
    ap.add_argument("--host-devices", type=int, default=2)
    ap.add_argument("--model", default="cartpole")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--reps", type=int, default=None)
    ap.add_argument("--summary", help="append the headline figures to this file (cameo-mcmc bench)")
    args = ap.parse_args()
    if "jax" in sys.modules:
        raise RuntimeError("run as a script: the device count is set before JAX starts")
    flags = os.environ.get("XLA_FLAGS", "")
    os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={args.host_devices}".strip()

    import jax

    import cameo_mcmc as cm
    from cameo_mcmc import models
    from summary import record

    steps = args.steps or (10 if args.quick else 40)
    reps = args.reps or (2 if args.quick else 3)
    devs = jax.devices()
    print(f"jax {jax.__version__}, backend {jax.default_backend()}, {len(devs)} devices "
          f"({devs[0].device_kind}); {os.cpu_count()} CPU cores; {args.model} MCwM, {steps} steps")
    model = models.get(args.model)
    alg = cm.mcwm(model)
    header = f"{'chains':>7} {'1 device s':>11} {f'{len(devs)} devices s':>12} {'speed-up':>9}"
    print(header + "\n" + "-" * len(header))
    for chains in args.chains:
        times = {}
        for label, use in (("one", devs[:1]), ("all", None)):
            run = lambda: cm.sample(alg, jax.random.key(0), num_chains=chains, num_steps=steps,  # noqa: E731
                                    progress=False, devices=use)
            jax.block_until_ready(run().positions)  # compile
            ts = []
            for _ in range(reps):
                t0 = time.perf_counter()
                jax.block_until_ready(run().positions)
                ts.append(time.perf_counter() - t0)
            times[label] = sorted(ts)[len(ts) // 2]
        print(f"{chains:7d} {times['one']:11.3f} {times['all']:12.3f} {times['one'] / times['all']:8.2f}x", flush=True)
        record(args.summary, f"sample {args.model} MCwM, {chains} chains: 1 device / {len(devs)} devices",
               times["one"] / times["all"], goal=">= 1.4x" if len(devs) == 2 else "")


if __name__ == "__main__":
    main()
