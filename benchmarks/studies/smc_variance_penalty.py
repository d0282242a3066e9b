"""Tempered SMC with a variance penalty in the exp-mean target (docs/smc.md, Pendulum):
l = mean_i G_i / T - kappa s^2 / (2 N T^2), s^2 the N returns' sample variance (Ceperley and
Dewing's penalty; kappa = 1 cancels the sigma^2 / (2 N T^2) term for Gaussian returns as N grows).
It replaces the SMC estimator's ``log_utility`` and runs ``benchmarks/smc_study.py``'s main with
the arguments given:

    KAPPA=1 python benchmarks/studies/smc_variance_penalty.py pendulum --populations 1 --seeds 1 2 3 4 5 6 7 8
"""

from __future__ import annotations

import os
import pathlib
import sys

import jax.numpy as jnp

import cameo_mcmc.kernels.smc_estimator as smc_estimator
from cameo_mcmc.episodes.estimators import log_utility

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # benchmarks/: smc_study
KAPPA = float(os.environ.get("KAPPA", "1"))


def penalised(values, temperature, utility="mean-exp"):
    """The exp-mean log-estimate less kappa s^2 / (2 N T^2); the mean-exp one unchanged."""
    if utility != "exp-mean":
        return log_utility(values, temperature, utility)
    n = values.shape[-1]
    var = jnp.var(values, axis=-1, ddof=1) if n > 1 else jnp.zeros(values.shape[:-1])
    return jnp.mean(values / temperature, axis=-1) - KAPPA * var / (2 * n * temperature ** 2)


if __name__ == "__main__":
    smc_estimator.log_utility = penalised
    import smc_study

    smc_study.main(sys.argv[1:])
