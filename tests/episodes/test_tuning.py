"""Choosing N from the sd of log U_N (Doucet et al. 2015's efficient range)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cameo_mcmc import cli

from cameo_mcmc import models
from cameo_mcmc.episodes.tuning import tune_num_episodes

CANDIDATES = (1, 2, 4, 8, 16, 32, 64)


def _synthetic(c):
    """log U_N ~ N(0, c^2 / N): the sd at N is c / sqrt(N), known exactly."""
    return lambda key, theta, n: 0.0 * theta[0] + c / jnp.sqrt(n) * jax.random.normal(key)


def test_picks_the_smallest_n_in_range_on_a_known_log_variance():
    """c = 4: sd 4, 2.8, 2, 1.41, 1, ... -> N = 8 is the first <= 1.7; c = 1: N = 1 already is.
    Guards an off-by-one in the choice, a variance taken for an sd, or an N that is not the
    estimator's (the sd must fall as 1/sqrt(N))."""
    choice = tune_num_episodes(_synthetic(4.0), np.zeros((3, 2)), candidates=CANDIDATES, num_repeats=400)
    assert choice.num_episodes == 8 and choice.reached
    np.testing.assert_allclose(np.median(choice.sd, 1), 4.0 / np.sqrt(CANDIDATES), rtol=0.12)
    table = choice.table()
    assert table.loc[8, "chosen"] and table.loc[8, "range"] == "in range" and table.loc[4, "range"] == "above"
    assert tune_num_episodes(_synthetic(1.0), np.zeros(2), candidates=(1, 4)).num_episodes == 1
    high = tune_num_episodes(_synthetic(40.0), np.zeros(2), candidates=(1, 64))
    assert not high.reached and high.num_episodes == 64


def test_model_path_measures_the_rl_estimator():
    """On the gridworld the uniform policy (theta = 0) has an sd of log U_N that falls with N
    (guards a pool reused across N's groups, which would make the estimates correlated)."""
    model = models.get("gridworld")
    zero = np.zeros(model.policy.num_params, np.float32)
    choice = tune_num_episodes(model, zero[None], candidates=(1, 4, 16), num_repeats=16)
    sd = choice.sd[:, 0]
    assert sd[0] > sd[1] > sd[2] > 0
    with pytest.raises(ValueError, match="num_repeats must be an integer >= 2"):
        tune_num_episodes(model, zero, num_repeats=1)
    with pytest.raises(ValueError, match="target_sd must satisfy"):
        tune_num_episodes(model, zero, target_sd=(2.0, 1.0))
    with pytest.raises(ValueError, match="num_params"):
        tune_num_episodes(model, np.zeros(3))


def test_cli_tune_prints_the_table(capsys):
    assert cli.main(["tune", "gridworld", "--chains", "2", "--steps", "10", "--thetas", "2",
                     "--repeats", "4", "--candidates", "1", "2"]) == 0
    out = capsys.readouterr().out
    assert "sd_median" in out and "efficient range 1-1.7" in out
    assert "chosen N =" in out or "no candidate reaches" in out
