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


def test_on_a_grid_one_pick_per_goal_path_or_one_in_all():
    """On the cliff: per path (the default) every row's greedy path is distinct and ends on the
    goal; ``per_path=False`` gives the single best, with its path. Fails on a grid run scored
    with per_path off (a path lookup that only the per-path branch computed)."""
    from cameo_mcmc import envs

    model = models.get("cliff")
    env = envs.make("cliff")
    thetas = np.stack([model.policy.init(jax.random.key(i)) for i in range(6)]).astype(np.float32)
    idata = az.from_dict(posterior={"theta": thetas.reshape(2, 3, -1)},
                         sample_stats={"is_accepted": np.ones((2, 3), bool)})
    per = validated_best(idata, model, num_episodes=3, burn_in=0.0)
    assert len(set(per["path"])) == len(per) and all(p.split()[-1] == str(env.goal) for p in per["path"])
    one = validated_best(idata, model, num_episodes=3, burn_in=0.0, per_path=False)
    assert len(one) == 1 and "path" in one.columns
