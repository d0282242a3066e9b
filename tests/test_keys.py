"""Raw uint32 keys (``jax.random.PRNGKey``) and typed keys (``jax.random.key``) give identical
results at every public entry point, and the subpackages are attributes of the package."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.kernels.numpyro_kernel import NumpyroKernel


@pytest.fixture(scope="module")
def model():
    return models.get("cliff")


def _same(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        if jax.dtypes.issubdtype(jnp.asarray(x).dtype, jax.dtypes.prng_key):
            x, y = jax.random.key_data(x), jax.random.key_data(y)
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def _both(fn):
    raw = jax.random.PRNGKey(7)
    return fn(raw), fn(jax.random.wrap_key_data(raw))


ENTRY_POINTS = {
    "rollout": lambda m: lambda k: cm.rollout(m.env, m.policy, jnp.zeros(m.policy.num_params), k, 3).returns(),
    "evaluate": lambda m: lambda k: m.evaluate(jnp.zeros(m.policy.num_params), k, 3),
    "pm init+step": lambda m: lambda k: m.algorithm("pm", num_episodes=3).step(
        k, m.algorithm("pm", num_episodes=3).init(jnp.zeros(m.policy.num_params), k)),
    "mcwm init+step": lambda m: lambda k: m.algorithm("mcwm", num_episodes=3).step(
        k, m.algorithm("mcwm", num_episodes=3).init(jnp.zeros(m.policy.num_params), k)),
    "cameo init+step": lambda m: lambda k: m.algorithm("cameo-paper", num_episodes=3, mu=1.0).step(
        k, m.algorithm("cameo-paper", num_episodes=3, mu=1.0).init(jnp.zeros(m.policy.num_params), k)),
    # CAMEO with a shared novelty: a population step over a batch of chains (here one)
    "cameo novelty init+step": lambda m: lambda k: m.algorithm("cameo", num_episodes=3, curiosity="counts").step(
        jax.random.split(k, 1), jax.vmap(m.algorithm("cameo", num_episodes=3, curiosity="counts").init)(
            jnp.zeros((1, m.policy.num_params)), jax.random.split(k, 1))),
    "pt-pm init+step": lambda m: lambda k: m.algorithm("pt-pm", num_levels=3, num_episodes=3).step(
        k, m.algorithm("pt-pm", num_levels=3, num_episodes=3).init(jnp.zeros(m.policy.num_params), k)),
    "sample": lambda m: lambda k: cm.sample(m.algorithm("pm", num_episodes=3), k, num_chains=2,
                                            num_steps=3, progress=False).positions,
    "sample_budget": lambda m: lambda k: cm.sample_budget(m.algorithm("pm", num_episodes=3), k, num_chains=2,
                                                          budget=50, segment=2).positions,
}


SLOW_KEYS = ("mcwm init+step", "sample_budget", "pt-pm init+step")  # same code paths as pm / sample


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_KEYS else n
                                  for n in sorted(ENTRY_POINTS)])
def test_raw_and_typed_keys_agree(model, name):
    """Each entry point accepts a raw PRNGKey and gives what wrap_key_data of it gives (the
    old crash: ``ValueError: Cannot broadcast to shape with fewer dimensions`` in rollout)."""
    a, b = _both(ENTRY_POINTS[name](model))
    _same(a, b)


def test_numpyro_wrapper_takes_both_keys(model):
    """numpyro's MCMC hands the kernel raw keys; typed keys give the same chain."""
    kern = NumpyroKernel(model.algorithm("pm", num_episodes=3))
    theta0 = jnp.zeros(model.policy.num_params)
    out = []
    for key in _both(lambda k: k):
        st = kern.init(key, 0, theta0, (), {})
        st = kern.sample(st, (), {})
        out.append(st.z["theta"])
    _same(out[0], out[1])


def test_bad_key_is_a_clear_error(model):
    with pytest.raises(ValueError, match="rng_key must be a jax.random.key"):
        cm.sample(model.algorithm("pm"), np.float32(3.0), num_chains=1, num_steps=1, progress=False)


def test_subpackages_are_attributes():
    """``import cameo_mcmc`` then ``cameo_mcmc.models.get`` (AttributeError before)."""
    import importlib
    import subprocess
    import sys

    code = ("import cameo_mcmc as cm; cm.models.get('cliff'); cm.diagnostics.to_inference_data; "
            "cm.tempering.tempered; print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "ok", out.stderr
    with pytest.raises(AttributeError):
        importlib.import_module("cameo_mcmc").no_such_thing


def test_named_streams_are_not_split_children():
    """The old derivation: fold_in(key, 1) == split(key, 2)[1], so the estimator's keys were
    children of the MH acceptance key. The named streams differ from every key of small
    splits and from each other."""
    from cameo_mcmc.keys import stream

    key = jax.random.key(11)
    data = lambda k: tuple(np.asarray(jax.random.key_data(k)).ravel())  # noqa: E731
    assert data(jax.random.fold_in(key, 1)) == data(jax.random.split(key, 2)[1])  # the trap
    children = {data(k) for n in (2, 3, 4, 8) for k in jax.random.split(key, n)}
    names = ("estimate", "train", "reset", "evaluation", "tempering")
    streams = {data(stream(key, n)) for n in names}
    assert len(streams) == len(names) and not streams & children
