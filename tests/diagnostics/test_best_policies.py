"""The validated best policy (``diagnostics.validated_best``): chosen on one set of fresh
episodes, scored on another, so its figure is not the winner's curse."""

import arviz as az
import jax
import numpy as np

from cameo_mcmc import models
from cameo_mcmc.diagnostics import behaviour as bh
from cameo_mcmc.diagnostics import validated_best


def test_the_validated_mean_is_not_the_selections_maximum():
    """200 candidates that are all one cartpole policy (a stochastic one: its returns vary): the
    selection's best mean is the maximum of 200 noisy means, above the policy's true mean; the
    validated mean, on other episodes, agrees with a long independent evaluation. Fails if the
    validation reused the selection's episodes (it would report the inflated maximum)."""
    model = models.get("cartpole")
    theta = np.asarray(0.3 * jax.random.normal(jax.random.key(0), (model.policy.num_params,)), np.float32)
    C, K = 4, 100
    idata = az.from_dict(posterior={"theta": np.broadcast_to(theta, (C, K, theta.size)).copy()},
                         sample_stats={"is_accepted": np.ones((C, K), bool)})
    best = validated_best(idata, model, num_episodes=20, seed=3)
    assert len(best) == 1 and list(best.columns[:4]) == ["chain", "draw", "selection_mean", "validated_mean"]
    truth = bh.evaluate_policies(model, theta[None], jax.random.key(11), 2000).returns
    mean, se = truth.mean(), truth.std() / np.sqrt(truth.size)
    row = best.iloc[0]
    assert row.selection_mean > mean + 4 * se  # the maximum of 200 means of 20 episodes
    assert row.validated_low <= mean + 3 * se and row.validated_high >= mean - 3 * se
    assert abs(row.validated_mean - mean) < abs(row.selection_mean - mean)
