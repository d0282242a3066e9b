import arviz as az
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpyro.infer import MCMC

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.kernels.numpyro_kernel import NumpyroKernel


def test_vectorized_chains_and_arviz():
    m = models.get("gridworld")
    mcmc = MCMC(NumpyroKernel(cm.mcwm(m, num_episodes=3)), num_warmup=0, num_samples=15,
                num_chains=3, chain_method="vectorized", progress_bar=False)
    mcmc.run(jax.random.key(0), extra_fields=("accept_prob", "is_accepted"))
    theta = mcmc.get_samples(group_by_chain=True)["theta"]
    assert theta.shape == (3, 15, m.policy.num_params)
    assert len({float(theta[c, 0, 0]) for c in range(3)}) == 3  # chains start apart
    idata = az.from_numpyro(mcmc)
    assert idata.posterior["theta"].shape == (3, 15, m.policy.num_params)
    assert "acceptance_rate" in idata.sample_stats


def test_generic_kernel_matches_the_driver_statistically():
    alg = cm.pseudo_marginal(lambda k, x: -0.5 * jnp.sum(x**2), 1.5)
    mcmc = MCMC(NumpyroKernel(alg), num_warmup=100, num_samples=4000, num_chains=4,
                chain_method="vectorized", progress_bar=False)
    mcmc.run(jax.random.key(1), init_params=jnp.zeros((4, 1)))
    x = np.asarray(mcmc.get_samples(group_by_chain=True)["theta"][..., 0], np.float64)
    assert abs(x.mean()) < 4 * float(az.mcse(x, method="mean"))
    assert abs((x**2).mean() - 1) < 4 * float(az.mcse(x**2, method="mean"))


@pytest.mark.parametrize("kernel", ["de", "cameo"])
def test_population_kernels_are_refused_with_one_clear_error(kernel):
    """DE and CAMEO's shared novelty move all chains at once; numpyro's MCMC steps one chain
    (it ended in ``IndexError: tuple index out of range`` from inside)."""
    algo = models.get("cliff").algorithm(kernel)
    with pytest.raises(ValueError, match="population kernel") as e:
        NumpyroKernel(algo)
    assert "\n" not in str(e.value)
