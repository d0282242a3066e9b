"""The multi-chain driver."""

import blackjax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models


def _alg():
    return cm.pseudo_marginal(lambda k, x: -0.5 * jnp.sum(x**2) + 0.3 * jax.random.normal(k), 1.0)


def test_shapes_and_memory_layout():
    res = cm.sample(_alg(), jax.random.key(0), num_chains=3, num_steps=50,
                    initial_positions=jnp.zeros((3, 2)), progress=False)
    assert res.positions.shape == (3, 50, 2)
    for leaf in jax.tree.leaves(res.infos):
        assert leaf.shape[:2] == (3, 50)
        assert leaf.size <= 3 * 50 * 2  # nothing bigger than C*K scalars per info field
    assert res.final_state.position.shape == (3, 2)
    np.testing.assert_array_equal(res.final_state.position, res.positions[:, -1])


def test_chains_are_independent_of_how_many_run_together():
    """Chain c under a key is the same chain whether run alone or among others (vmap)."""
    alg = _alg()
    x0 = jnp.arange(8.0).reshape(4, 2)
    res = cm.sample(alg, jax.random.key(1), num_chains=4, num_steps=30, initial_positions=x0,
                    progress=False)
    # Re-run chain 2 by hand with the driver's documented keys.
    k_pos, k_init, k_steps = jax.random.split(jax.random.key(1), 3)
    state = alg.init(x0[2], jax.random.split(k_init, 4)[2])
    for k in range(30):
        state, _ = alg.step(jax.random.split(jax.random.fold_in(k_steps, k), 4)[2], state)
        np.testing.assert_allclose(state.position, res.positions[2, k], rtol=1e-6)


def test_same_key_same_result_and_progress_bar_runs(capsys):
    a = cm.sample(_alg(), jax.random.key(2), num_chains=2, num_steps=20,
                  initial_positions=jnp.zeros((2, 2)), progress=True)
    b = cm.sample(_alg(), jax.random.key(2), num_chains=2, num_steps=20,
                  initial_positions=jnp.zeros((2, 2)), progress=False)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert "20/20" in capsys.readouterr().err


def test_model_kernels_draw_initial_positions_from_the_policy():
    model = models.get("gridworld")
    res = cm.sample(cm.mcwm(model, num_episodes=2), jax.random.key(0), num_chains=2, num_steps=3,
                    progress=False)
    assert res.initial_positions.shape == (2, model.policy.num_params)
    # theta_0 ~ N(0, sigma_p^2 I) with sigma_p = 0.5: the sd of 2 x D draws within 15 % of 0.5
    # (0.2 < sd < 1 also passed a policy drawn at sigma 0.25 or 0.9), and they are the policy's
    # own draws from the positions key (a sampler that drew with another key or scale fails).
    assert abs(float(jnp.std(res.initial_positions)) - 0.5) < 0.075
    k_pos = jax.random.split(jax.random.key(0), 3)[0]
    want = jax.vmap(model.policy.init)(jax.random.split(k_pos, 2))
    np.testing.assert_array_equal(np.asarray(res.initial_positions), np.asarray(want))


def test_bad_input():
    alg = _alg()
    with pytest.raises(ValueError, match="initial_positions is required"):
        cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=3)
    with pytest.raises(ValueError, match="num_chains"):
        cm.sample(alg, jax.random.key(0), num_chains=0, num_steps=3, initial_positions=jnp.zeros((0, 2)))
    with pytest.raises(ValueError, match="num_steps"):
        cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=0, initial_positions=jnp.zeros((2, 2)))
    with pytest.raises(ValueError, match="leading dimension num_chains=2"):
        cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=3, initial_positions=jnp.zeros((3, 2)))
    model = models.get("cartpole")
    with pytest.raises(ValueError, match="num_params=58"):
        cm.sample(cm.mcwm(model), jax.random.key(0), num_chains=2, num_steps=3,
                  initial_positions=jnp.zeros((2, 5)))


def test_resuming_from_final_state_continues_the_chain():
    model = models.get("gridworld")
    alg = cm.cameo(model, num_episodes=3, curiosity=dict(aggregation="standardised"))  # the paper's Phi
    a = cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=4, progress=False)
    b = cm.sample(alg, jax.random.key(1), num_chains=2, num_steps=3, progress=False,
                  initial_state=a.final_state)
    assert int(b.final_state.step[0]) == 7  # the step counter (and Phi) carried over
    assert int(b.final_state.curiosity.num_updates[0]) == 7 * 5


def test_evaluation_inside_the_scan():
    model = models.get("cartpole")
    res = cm.sample(cm.mcwm(model, num_episodes=3), jax.random.key(0), num_chains=2, num_steps=4,
                    progress=False, evaluation_episodes=5)
    ev = res.evaluations
    assert ev.mean_return.shape == (2, 4) and ev.solved.dtype == jnp.bool_
    assert (np.asarray(ev.mean_length) == np.asarray(ev.mean_return)).all()  # +1 per step
    assert res.metadata["kernel"] == "mcwm" and res.metadata["num_steps"] == 4


def test_reused_compilation_still_uses_each_calls_keys():
    model = models.get("cartpole")
    alg = cm.mcwm(model, num_episodes=3)
    a = cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=3, progress=False, evaluation_episodes=2)
    b = cm.sample(alg, jax.random.key(1), num_chains=2, num_steps=3, progress=False, evaluation_episodes=2)
    # progress=True never uses the cache: the reference for both cached calls.
    ref_a = cm.sample(alg, jax.random.key(0), num_chains=2, num_steps=3, progress=True, evaluation_episodes=2)
    ref_b = cm.sample(alg, jax.random.key(1), num_chains=2, num_steps=3, progress=True, evaluation_episodes=2)
    assert not np.array_equal(a.positions, b.positions)
    for got, ref in ((a, ref_a), (b, ref_b)):
        np.testing.assert_array_equal(got.positions, ref.positions)
        np.testing.assert_array_equal(got.evaluations.mean_return, ref.evaluations.mean_return)


def test_sample_budget_spends_the_budget_in_segments():
    """Chains run until the env-step budget is spent, overshooting by less than a segment;
    draws concatenate in order. Fails if the budget counted MH steps, or segments restarted."""
    from cameo_mcmc.diagnostics.inference_data import env_steps

    model = models.get("gridworld")
    alg = cm.mcwm(model, num_episodes=3)
    res = cm.sample_budget(alg, jax.random.key(0), num_chains=2, budget=3000, segment=10)
    spent = env_steps(res.infos)
    assert spent.sum() >= 3000
    assert spent[:, :-10].sum() < 3000  # one segment fewer would not have reached it
    assert res.positions.shape[1] % 10 == 0 and res.metadata["env_step_budget"] == 3000
    np.testing.assert_array_equal(res.positions[:, -1], res.final_state.position)
    capped = cm.sample_budget(alg, jax.random.key(0), num_chains=2, budget=10**9, segment=10, max_steps=30)
    assert capped.positions.shape[1] == 30 and capped.metadata["env_steps"] < 10**9


def test_initial_states_are_the_fresh_runs_start():
    """``initial_states`` (what ``sample_budget`` starts from, so that its segments share one
    compiled program) gives the states ``sample`` makes itself: continuing from them is the
    fresh run. Fails if its keys or positions drifted from ``sample``'s split."""
    from cameo_mcmc.sampling.driver import initial_states

    alg = models.get("gridworld").algorithm("pm", num_episodes=2)
    key = jax.random.key(3)
    fresh = cm.sample(alg, key, num_chains=2, num_steps=4, progress=False)
    start = initial_states(alg, key, num_chains=2)
    cont = cm.sample(alg, key, num_chains=2, num_steps=4, progress=False, initial_state=start)
    np.testing.assert_array_equal(cont.initial_positions, fresh.initial_positions)
    np.testing.assert_array_equal(cont.positions, fresh.positions)
    np.testing.assert_array_equal(cont.infos.proposal_log_estimate, fresh.infos.proposal_log_estimate)


def test_progress_bar_does_not_recompile():
    """``sample(progress=True)`` (the default) closed over a fresh tqdm bar on every call, so
    every call compiled the program again; now the bar is reached through a module-level
    callback and the compiled program is cached like the bar-less one."""
    import cameo_mcmc as cm
    from cameo_mcmc import models
    from cameo_mcmc.sampling import driver as sampler

    algo = models.get("cliff").algorithm("pm", num_episodes=2)
    sampler._COMPILED.clear()
    for seed in (0, 1):
        cm.sample(algo, jax.random.key(seed), num_chains=2, num_steps=3, progress=True)
    assert len(sampler._COMPILED) == 1
    (fn,) = sampler._COMPILED.values()
    assert fn._cache_size() == 1


def test_model_algorithm_keeps_its_model_through_replace():
    """A model kernel's step wrapped with ``replace(algorithm=...)`` keeps its model (so ``sample``
    draws the initial positions) and its name (so the diagnostics record the kernel); the bare
    algorithm is a plain ``SamplingAlgorithm`` that ``sample`` runs from given positions."""
    model = models.get("gridworld")
    algo = cm.mcwm(model, num_episodes=2)
    bare = blackjax.base.SamplingAlgorithm(algo.init, lambda k, s: algo.step(k, s))
    wrapped = algo.replace(algorithm=bare)
    assert wrapped.model is model and wrapped.kernel_name == "mcwm"
    assert wrapped.hyperparameters == algo.hyperparameters
    res = cm.sample(wrapped, jax.random.key(0), num_chains=1, num_steps=2, progress=False)
    assert res.metadata["kernel"] == "mcwm"
    plain = cm.sample(bare, jax.random.key(0), num_chains=1, num_steps=2, progress=False,
                      initial_positions=res.initial_positions)
    assert plain.metadata["kernel"] == "custom"
    np.testing.assert_array_equal(np.asarray(plain.positions), np.asarray(res.positions))
