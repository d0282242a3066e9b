"""Run a cameo-mcmc kernel through ``numpyro.infer.MCMC`` and read it with ArviZ.

    python examples/numpyro_mcmc.py [--model gridworld] [--samples 100] [--chains 4]
"""

import argparse

import arviz as az
import jax
from numpyro.infer import MCMC

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.kernels.numpyro_kernel import NumpyroKernel


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--model", default="cartpole", choices=models.NAMES)
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    model = models.get(args.model)
    kernel = NumpyroKernel(cm.mcwm(model))
    mcmc = MCMC(kernel, num_warmup=0, num_samples=args.samples, num_chains=args.chains,
                chain_method="vectorized", progress_bar=False)
    mcmc.run(jax.random.key(args.seed), extra_fields=("accept_prob", "is_accepted", "log_estimate"))
    idata = az.from_numpyro(mcmc)
    print(idata)
    acc = idata.sample_stats["is_accepted"].mean("draw").values
    print("acceptance per chain:", " ".join(f"{a:.2f}" for a in acc))
    print(az.summary(idata.sample_stats, var_names=["log_estimate"], kind="diagnostics"))
    return idata


if __name__ == "__main__":
    main()
