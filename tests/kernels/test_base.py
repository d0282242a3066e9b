"""The kernel base: every kernel's info begins with the ``KernelInfo`` core and reports its
env steps; the registry builds every kernel name; ``ModelSamplingAlgorithm`` keeps its model."""

import jax
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.kernels.base import CORE_FIELDS, KERNELS, ModelSamplingAlgorithm, core
from cameo_mcmc.kernels.cameo import CAMEOInfo
from cameo_mcmc.kernels.pseudo_marginal import PseudoMarginalInfo
from cameo_mcmc.kernels.registry import build
from cameo_mcmc.kernels.parallel_tempering import TemperingInfo


@pytest.mark.parametrize("info_type", [PseudoMarginalInfo, CAMEOInfo, TemperingInfo])
def test_every_info_begins_with_the_core(info_type):
    """A kernel whose record renames or reorders a core field (the drift that made the
    conversion branch on kernel types) fails here."""
    assert info_type._fields[: len(CORE_FIELDS)] == CORE_FIELDS


@pytest.mark.parametrize("kernel, episodes_per_level", [("pm", 1), ("mcwm", 2), ("cameo", 2), ("pt-pm", 1), ("de", 1)])
def test_env_steps_are_the_episodes_simulated(kernel, episodes_per_level):
    """``env_steps`` is every env step the step simulated: on the gridworld each of the N
    episodes lasts 1 to 50 steps, so a step costs between N and 50 N per estimate and level
    (tempered levels reported 0 when their estimator's aux was wrapped)."""
    model = models.get("gridworld")
    hyper = dict(num_episodes=3) if kernel != "pt-pm" else dict(num_episodes=3, num_levels=3)
    chains = 4 if kernel == "de" else 2
    res = cm.sample(build(model, kernel, **hyper), jax.random.key(1), num_chains=chains, num_steps=4, progress=False)
    steps = np.asarray(core(res.infos).env_steps)
    levels = 3 if kernel == "pt-pm" else 1
    low, high = 3 * episodes_per_level * levels, 50 * 3 * episodes_per_level * levels
    assert steps.shape == (chains, 4) and ((steps >= low) & (steps <= high)).all(), steps


def test_registry_builds_every_name_and_refuses_others():
    model = models.get("gridworld")
    for name in KERNELS:
        algo = build(model, name, num_episodes=2)
        assert isinstance(algo, ModelSamplingAlgorithm) and algo.kernel_name == name and algo.model is model
    with pytest.raises(ValueError, match="kernel must be one of"):
        build(model, "hmc")


def test_replace_keeps_the_model():
    """``_replace`` (BlackJAX utilities use it) keeps model, name and hyperparameters."""
    algo = cm.mcwm(models.get("gridworld"), num_episodes=2)
    again = algo._replace(step=algo.step)
    assert again.model is algo.model and again.kernel_name == "mcwm" and again.hyperparameters == algo.hyperparameters
    init, step = again  # still the (init, step) NamedTuple
    assert step is algo.step
