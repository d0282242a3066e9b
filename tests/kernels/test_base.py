"""The kernel base: every kernel's info begins with the ``KernelInfo`` core and reports its
env steps; the registry builds every kernel name, each with BlackJAX's calling convention and
its record (``ModelAlgorithm``) beside the plain algorithm."""

import jax
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from blackjax.base import SamplingAlgorithm

from cameo_mcmc.kernels.base import CORE_FIELDS, ModelAlgorithm, PopulationAlgorithm, core, is_smc
from cameo_mcmc.kernels.smc_model import SMCAlgorithm
from cameo_mcmc.kernels import specs
from cameo_mcmc.kernels.specs import KERNELS
from cameo_mcmc.kernels.cameo import CAMEOInfo
from cameo_mcmc.kernels.numpyro_kernel import NumpyroKernel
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
    """Every registered name builds its own spec's kernel, recorded under that spec's name (the
    alias ``cameo`` under the CAMEO it builds), so nothing guesses which ran; an unknown name is
    one line with the nearest."""
    model = models.get("gridworld")
    for name in KERNELS:
        algo = build(model, name, num_episodes=2)
        own = "cameo-novelty" if name == "cameo" else name  # the gridworld's CAMEO
        assert isinstance(algo, ModelAlgorithm) and algo.kernel_name == own and algo.model is model
        assert specs.spec_of(algo).name == own
        assert specs.spec_of(algo).population == isinstance(algo.algorithm, PopulationAlgorithm)
        if specs.spec_of(algo).driver == "sample_smc":  # a population annealed level by level
            assert isinstance(algo.algorithm, SMCAlgorithm) and is_smc(algo)
            continue
        assert type(algo.algorithm) in (SamplingAlgorithm, PopulationAlgorithm)  # a plain pair, no attributes
    with pytest.raises(ValueError, match="kernel must be one of"):
        build(model, "hmc")
    with pytest.raises(ValueError, match="did you mean 'cameo-paper'"):
        build(model, "cameo_paper")


def test_a_kernel_registered_without_a_spec_is_refused():
    """A kernel name added to the registry without a ``KernelSpec`` (what the CLI, ``sample``'s
    phases and the docs read) fails the registry's check."""
    specs.check_registry(KERNELS)
    with pytest.raises(RuntimeError, match="without a KernelSpec"):
        specs.check_registry(KERNELS + ("hmc",))


def test_a_hyperparameter_of_another_kernel_names_its_owner():
    """``mcwm(model, explore_steps=...)`` and ``cameo(cliff, mu=...)``: one line naming the
    kernel that takes it, not a bare "unknown" (nor, for mu, a quiet switch of CAMEOs)."""
    cliff = models.get("cliff")
    with pytest.raises(ValueError, match="explore_steps is cameo-novelty's"):
        build(cliff, "mcwm", explore_steps=10)
    with pytest.raises(ValueError, match="model.algorithm\\('cameo-paper'"):
        build(cliff, "cameo", mu=0.5)
    with pytest.raises(ValueError, match="de_scale is de's"):
        build(cliff, "pm", de_scale=0.1)


@pytest.mark.parametrize("name", KERNELS)
def test_every_kernel_takes_blackjaxs_calling_convention(name):
    """``init(position, rng_key)`` then ``step(rng_key, state)`` for a per-chain kernel, or
    ``step(keys[chain], states[chain])`` for a population kernel, whose type says so. Fails if a
    kernel's module swapped the argument order or a population kernel passed for a per-chain one."""
    model = models.get("gridworld")
    hyper = dict(num_episodes=2, num_levels=2) if name.startswith("pt-") else dict(num_episodes=2)
    algo = build(model, name, **hyper)
    theta = model.policy.init(jax.random.key(0))
    if isinstance(algo.algorithm, SMCAlgorithm):  # BlackJAX's SMC convention: init, step(key, state)
        state, _ = algo.init(jax.random.key(1))
        new, info = algo.step(jax.random.key(2), state)
        assert new.position.shape == state.position.shape and 0 < float(new.tempering) <= 1
    elif isinstance(algo.algorithm, PopulationAlgorithm):
        keys = jax.random.split(jax.random.key(1), 4)
        states = jax.vmap(algo.init)(jax.numpy.stack([theta] * 4), keys)
        new, info = algo.step(jax.random.split(jax.random.key(2), 4), states)
        assert new.position.shape == (4, model.policy.num_params) and info.is_accepted.shape == (4,)
        with pytest.raises(ValueError, match="population kernel"):
            NumpyroKernel(algo)
    else:
        state = algo.init(theta, jax.random.key(1))
        new, info = algo.step(jax.random.key(2), state)
        assert new.position.shape == theta.shape and info.is_accepted.shape == ()


def test_the_record_is_read_only_and_replace_keeps_it():
    """A kernel's record cannot be changed in place (a study once rewrote an algorithm's
    hyperparameters after the run); ``replace(algorithm=...)`` wraps the step and keeps the
    model, name and hyperparameters; unpacking gives the algorithm's pair."""
    algo = cm.mcwm(models.get("gridworld"), num_episodes=2)
    with pytest.raises(TypeError):
        algo.hyperparameters["sigma"] = 1.0
    again = algo.replace(algorithm=SamplingAlgorithm(algo.init, lambda k, s: algo.step(k, s)))
    assert again.model is algo.model and again.kernel_name == "mcwm" and again.hyperparameters == algo.hyperparameters
    init, step = again
    assert init is algo.init and step is again.algorithm.step


@pytest.mark.parametrize("name", ["de", "cameo-novelty"])
def test_a_population_step_given_one_chains_state_says_how_to_call_it(name):
    """A population kernel's ``step`` with one chain's state (what a BlackJAX user tries first):
    one line naming the stacked call, not ``IndexError: Too many indices`` from inside it."""
    model = models.get("cliff")
    algo = build(model, name, num_episodes=2)
    theta = model.policy.init(jax.random.key(0))
    state = algo.init(theta, jax.random.key(1))
    with pytest.raises(ValueError, match="is a population kernel: step\\(keys\\[chain\\], states\\[chain\\]\\)"):
        algo.step(jax.random.key(2), state)
    states = jax.vmap(algo.init)(jax.numpy.stack([theta] * 4), jax.random.split(jax.random.key(1), 4))
    with pytest.raises(ValueError, match="keys must be one per chain"):
        algo.step(jax.random.split(jax.random.key(2), 3), states)
