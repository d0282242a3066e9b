"""What ``sample`` returns: the documented shapes of ``SampleResult`` and of the in-scan fresh
``Evaluation`` of every draw, whose ``solved`` is the model's test on its ``mean_return``."""

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.sampling.result import Evaluation, SampleResult


def test_shapes_and_the_evaluation_agree_with_the_models_test():
    """Fails if the result's axes were [draw, chain], if the evaluations were of the initial
    point only, or if ``solved`` disagreed with the mean return it comes from."""
    model = models.get("gridworld")
    res = cm.sample(model.algorithm("pm", num_episodes=2), jax.random.key(0), num_chains=3, num_steps=6,
                    progress=False, evaluation_episodes=4)
    assert isinstance(res, SampleResult) and isinstance(res.evaluations, Evaluation)
    D = model.policy.num_params
    assert res.positions.shape == (3, 6, D) and res.initial_positions.shape == (3, D)
    assert res.infos.is_accepted.shape == (3, 6) and res.final_state.position.shape == (3, D)
    np.testing.assert_array_equal(np.asarray(res.final_state.position), np.asarray(res.positions[:, -1]))
    ev = res.evaluations
    assert ev.mean_return.shape == ev.solved.shape == ev.mean_length.shape == (3, 6)
    np.testing.assert_array_equal(np.asarray(ev.solved), np.asarray(ev.mean_return) >= model.solved_threshold)
    assert np.all((np.asarray(ev.mean_length) >= 1) & (np.asarray(ev.mean_length) <= model.env.max_steps))
    assert res.metadata["kernel"] == "pm"
