"""Any JAX network as a policy: the flat theta of ``jax.flatten_util``, the same logits as the
network itself, and a flax module sampled, exported and reloaded with the same actions."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import diagnostics, models
from cameo_mcmc.episodes.network_policy import NetworkPolicy
from cameo_mcmc.episodes.policy import Policy


def two_layer(params, obs):
    """A plain function of one observation: tanh hidden layer, then logits."""
    return jnp.tanh(obs @ params["hidden"]["w"] + params["hidden"]["b"]) @ params["out"]


def numpy_two_layer(params, obs):
    p = jax.tree.map(np.asarray, params)
    return np.tanh(obs @ p["hidden"]["w"] + p["hidden"]["b"]) @ p["out"]


EXAMPLE = {"hidden": {"w": np.zeros((4, 5), np.float32), "b": np.zeros(5, np.float32)},
           "out": np.zeros((5, 2), np.float32)}


def test_theta_layout_matches_the_names_and_the_network():
    """theta component i is the entry ``param_names()[i]`` names, and the logits are the
    network's own on the unravelled pytree (a numpy computation of it). Fails if the names were
    built in another order than ravel_pytree's, or the logits skipped the unravel."""
    pol = NetworkPolicy(two_layer, EXAMPLE, 4, 2)
    assert isinstance(pol, Policy) and pol.num_params == 4 * 5 + 5 + 5 * 2
    names = pol.param_names()
    assert len(names) == pol.num_params == len(set(names))
    for i in (0, 7, 24, 34):
        tree = pol.unravel(jnp.zeros(pol.num_params).at[i].set(1.0))
        (path,) = [n for n in names if n == names[i]]
        leaf_name, idx = path.split("[")
        leaf = tree
        for k in leaf_name.split("/"):
            leaf = leaf[k]
        index = tuple(int(j) for j in idx.rstrip("]").split(","))
        assert float(leaf[index]) == 1.0 and float(sum(jnp.sum(x) for x in jax.tree.leaves(tree))) == 1.0
    theta = jax.random.normal(jax.random.key(0), (pol.num_params,))
    obs = np.asarray(jax.random.normal(jax.random.key(1), (3, 7, 4)))
    want = numpy_two_layer(pol.unravel(theta), obs)
    np.testing.assert_allclose(np.asarray(pol.logits(theta, obs)), want, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(pol.numpy_logits(np.asarray(theta), obs[0, 0]), want[0, 0], rtol=1e-5, atol=1e-6)
    lp = np.asarray(pol.log_probs(theta, obs))
    np.testing.assert_allclose(np.exp(lp).sum(-1), 1.0, rtol=1e-5)
    np.testing.assert_array_equal(np.asarray(pol.greedy(theta, obs)), want.argmax(-1))


def test_init_and_bad_networks():
    """theta_0 is N(0, init_scale^2) without an init_fn, ravel(init_fn(key)) with one; a network
    whose output is not [num_actions] logits, or params that are not floats, fail at once."""
    pol = NetworkPolicy(two_layer, EXAMPLE, 4, 2, init_scale=0.1)
    th = np.asarray(jax.vmap(pol.init)(jax.random.split(jax.random.key(0), 200)))
    assert th.shape == (200, pol.num_params) and abs(th.std() - 0.1) < 0.005
    own = NetworkPolicy(two_layer, EXAMPLE, 4, 2, init_fn=lambda k: jax.tree.map(
        lambda x: jnp.full_like(x, 3.0), EXAMPLE))
    np.testing.assert_array_equal(np.asarray(own.init(jax.random.key(0))), 3.0)
    with pytest.raises(ValueError, match=r"logits of shape \(3,\)"):
        NetworkPolicy(two_layer, EXAMPLE, 4, 3)
    with pytest.raises(ValueError, match="failed"):
        NetworkPolicy(two_layer, EXAMPLE, 6, 2)
    with pytest.raises(ValueError, match="floating-point"):
        NetworkPolicy(two_layer, {"w": np.zeros(3, np.int32)}, 4, 2)
    with pytest.raises(ValueError, match="does not fit"):
        models.custom(cm.envs.make("cliff"), name="x", solved_threshold=0.0, policy=pol)


def test_flax_module_samples_exports_and_reloads_with_the_same_actions(tmp_path):
    """A flax module's policy on the gridworld: theta_0 is the module's own init, sampled by the
    exact PM kernel, exported, and reloaded by ``load_policy`` (with the model: a network cannot
    be rebuilt from a file) playing the sampled theta's actions and probabilities. Fails if the
    portfolio stored another layout than the policy's, or load_policy rebuilt the paper's MLP."""
    nn = pytest.importorskip("flax.linen")

    class Net(nn.Module):
        @nn.compact
        def __call__(self, x):
            return nn.Dense(4)(nn.relu(nn.Dense(6)(x)))

    env = cm.envs.make("gridworld", obs="coords", pit="restart")
    pol = NetworkPolicy.from_flax(Net(), env)
    key = jax.random.key(3)
    flat, _ = jax.flatten_util.ravel_pytree(Net().init(key, jnp.zeros(env.obs_size)))
    np.testing.assert_array_equal(np.asarray(pol.init(key)), np.asarray(flat))
    model = models.custom(env, name="my-grid", solved_threshold=-20.0, policy=pol, num_episodes=4, num_steps=30)
    result = cm.sample(model.algorithm(), jax.random.key(0), num_chains=2, num_steps=30, progress=False)
    idata = diagnostics.to_inference_data(result, model, seed=0)
    assert list(idata.posterior["param"].values[:2]) == pol.param_names()[:2]
    assert idata.posterior.attrs["policy"] == "network"
    folio = cm.portfolio(idata, model, distinct="theta", num_episodes=5, burn_in=0.0)
    path = cm.save_portfolio(folio, tmp_path / "p.nc")
    with pytest.raises(ValueError, match="pass model="):
        cm.load_policy(path, 0)
    with pytest.raises(ValueError, match="is not the portfolio's"):
        cm.load_policy(path, 0, model=models.get("gridworld"))
    played = cm.load_policy(path, 0, model=model, greedy=True)
    theta = jnp.asarray(folio["theta"].values[0])
    for cell in range(env.num_cells):
        obs = env.observe(env.from_index(jnp.int32(cell)))
        want = np.asarray(jax.nn.softmax(pol.logits(theta, obs)))
        np.testing.assert_allclose(played.probs(cell), want, rtol=1e-5, atol=1e-7)
        assert played(cell) == int(pol.greedy(theta, obs))
    assert "Unknown model" in open(diagnostics.report(idata, tmp_path / "r.html")).read()
    assert "Unknown model" not in open(diagnostics.report(idata, tmp_path / "r2.html", model=model)).read()
