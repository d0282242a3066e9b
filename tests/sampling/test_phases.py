"""A kernel's phases read from its spec (``sampling.phases``): the exploration fitted to the
run or refused, ended at an env-step budget, marked in the result; the CLI and the API build
and run the same kernel."""

import jax
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import diagnostics, models
from cameo_mcmc.cli import build_parser
from cameo_mcmc.cli.common import sample_model
from cameo_mcmc.cli.run import run_setup
from cameo_mcmc.kernels import specs

CLIFF = models.get("cliff")


def test_the_models_exploration_is_fitted_to_a_shorter_run():
    """``sample(cameo(cliff), num_steps=40)``: the model's 4000-of-16000 exploration becomes 10
    of 40, the result says so and its draws from step 10 on are the exact chain's (w = 0).
    Fails if the run explored for all its steps and returned them as draws."""
    r = cm.sample(cm.cameo(CLIFF, num_episodes=2), jax.random.key(0), num_chains=4, num_steps=40, progress=False)
    assert r.metadata["phases"] == {"exploration": [0, 10], "exact": [10, 40]}
    assert r.metadata["exploration_fitted"]["fitted_from"]["explore_steps"] == 4000
    w = np.asarray(r.infos.curiosity_weight)
    assert (w[:, :10] > 0).all() and (w[:, 10:] == 0).all()
    idata = diagnostics.to_inference_data(r, CLIFF)
    assert idata.warmup_posterior.sizes["draw"] == 10 and idata.posterior.sizes["draw"] == 30


def test_a_given_exploration_is_kept_or_refused_in_one_line():
    """A schedule the user gave is never rescaled; one longer than the run is a one-line error
    naming the fix (not a run of exploration draws returned as samples)."""
    with pytest.raises(ValueError, match="no draw would come from the task's target; pass num_steps > 50"):
        cm.sample(cm.cameo(CLIFF, num_episodes=2, explore_steps=50), jax.random.key(0), num_chains=4,
                  num_steps=40, progress=False)
    r = cm.sample(cm.cameo(CLIFF, num_episodes=2, explore_steps=3), jax.random.key(0), num_chains=4, num_steps=6,
                  progress=False)
    assert r.metadata["phases"] == {"exploration": [0, 3], "exact": [3, 6]} and "exploration_fitted" not in r.metadata


def test_a_budget_gives_the_exploration_its_share():
    """``sample_budget`` of the cliff's CAMEO: an exploration phase, then the exact chain (w = 0),
    marked in the result. Fails if the exploration ran for the schedule's 2000 steps (no exact
    draws within the budget) or the phases were not joined."""
    b = cm.sample_budget(cm.cameo(CLIFF, num_episodes=2), jax.random.key(1), num_chains=4, budget=8000, segment=5)
    (e0, e1), (x0, x1) = b.metadata["phases"]["exploration"], b.metadata["phases"]["exact"]
    assert e0 == 0 and 0 < e1 == x0 < x1 == b.positions.shape[1]
    w = np.asarray(b.infos.curiosity_weight)
    assert (w[:, :e1] > 0).all() and (w[:, e1:] == 0).all()
    assert b.metadata["hyperparameters"]["explore_steps"] == e1


CLI_FLAGS = {"cameo": [], "cameo-paper": ["--mu", "0.5"], "cameo-novelty": ["--curiosity-weight", "3"],
             "mcwm": [], "pm": ["--utility", "exp-mean"], "de": [], "langevin": [],
             "smc": ["--particles", "8", "--moves", "1"]}
API_HYPER = {"cameo": {}, "cameo-paper": dict(mu=0.5), "cameo-novelty": dict(curiosity_weight=3.0),
             "mcwm": {}, "pm": dict(utility="exp-mean"), "de": {}, "langevin": {},
             "smc": dict(num_particles=8, num_moves=1)}


@pytest.mark.parametrize("name", sorted(CLI_FLAGS))
def test_the_cli_and_the_api_build_the_same_kernel(name):
    """``cameo-mcmc run cliff --kernel NAME`` (its flags through ``run_setup`` and ``sample_model``,
    what ``run`` samples) and ``cm.sample(model.algorithm(NAME, ...))`` with the same
    hyperparameters: the same draws. Fails if the CLI keeps a kernel protocol of its own (a
    schedule fitted differently, a flag read into another hyperparameter). The tempered kernels
    are left out: the CLI adapts their ladder first (``sample_tempered``)."""
    assert set(CLI_FLAGS) | {"pt-pm", "pt-mcwm", "pt-cameo"} == set(specs.SPECS)
    args = build_parser().parse_args(["run", "cliff", "--kernel", name, "--chains", "4", "--steps", "8",
                                      "--num-episodes", "2", "--seed", "3", *CLI_FLAGS[name]])
    model, kernel, hyper = run_setup(args)
    cli = sample_model(model, kernel, hyper, args.chains, args.steps, args.seed, False)
    algo = model.algorithm(name, num_episodes=2, **API_HYPER[name])
    if specs.get(name).driver == "sample_smc":  # populations as the chains
        api = cm.sample_smc(algo, jax.random.key(3), num_populations=4, progress=False)
    else:
        api = cm.sample(algo, jax.random.key(3), num_chains=4, num_steps=8, progress=False)
    api = diagnostics.to_inference_data(api, model, seed=3)
    for group in ("posterior", "warmup_posterior"):
        assert (group in cli.groups()) == (group in api.groups())
        if group in cli.groups():
            np.testing.assert_array_equal(cli[group]["theta"].values, api[group]["theta"].values)
