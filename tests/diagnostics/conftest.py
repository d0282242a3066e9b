import jax
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models


@pytest.fixture(scope="session")
def grid_run():
    """A small run of the paper's CAMEO (one Phi per chain) on the gridworld, with in-scan
    evaluation episodes."""
    model = models.get("gridworld")
    result = cm.sample(cm.cameo(model, num_episodes=8, curiosity=dict(aggregation="standardised")),
                       jax.random.key(0), num_chains=3,
                       num_steps=120, progress=False, evaluation_episodes=4)
    return model, result


@pytest.fixture(scope="session")
def cliff_mcwm_run():
    model = models.get("cliff")
    result = cm.sample(cm.mcwm(model, num_episodes=6), jax.random.key(1), num_chains=2,
                       num_steps=80, progress=False)
    return model, result
