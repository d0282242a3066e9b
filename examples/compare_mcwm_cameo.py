"""CAMEO against the MCwM baseline with the same env-step budget, on one or more models.

    python examples/compare_mcwm_cameo.py cliff gridworld [--budget 400000] [--out runs/compare]

The same as ``cameo-mcmc compare``; this script shows the calls it makes.
"""

import argparse
import sys

from cameo_mcmc.cli import main as cli


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("models", nargs="*", default=["cliff", "gridworld"])
    ap.add_argument("--budget", type=int, default=None)
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--out", default="runs/compare")
    args = ap.parse_args(argv)
    cmd = ["compare", *args.models, "--chains", str(args.chains), "--out", args.out]
    if args.budget:
        cmd += ["--budget", str(args.budget)]
    return cli(cmd)


if __name__ == "__main__":
    sys.exit(main())
