"""Diversity and risk of retained policies (``diagnostics.behaviour``) on hand-built policies
and episodes whose answers are known."""

import numpy as np

from cameo_mcmc import diagnostics as dg
from cameo_mcmc import envs
from cameo_mcmc.diagnostics import behaviour as bh


def test_shortest_paths_and_greedy_paths():
    grid = envs.make("gridworld")
    assert bh.count_shortest_paths(grid) == (6, 8)  # C(6,3) = 20 minus the 12 through cell 5
    cliff = envs.make("cliff")
    assert bh.count_shortest_paths(cliff) == (13, 1)
    # A hand-built "always right" policy on coords: the greedy path walks into the cliff.
    from cameo_mcmc import MLPPolicy

    env = envs.make("cliff", obs="coords")
    policy = MLPPolicy.for_env(env)
    theta = np.zeros(policy.num_params, np.float32)
    theta[-3] = 5.0  # b2[1]: action 1 (right) everywhere
    (path,) = bh.greedy_paths(env, policy, theta[None])
    assert path == (36, 37)
    assert path == bh.greedy_path(env, policy, theta)
    assert bh.path_risk(cliff, tuple([36, 24] + list(range(25, 36)) + [47])) == "edge"
    assert bh.path_risk(cliff, tuple([36, 24, 12, 0] + list(range(1, 12)) + [23, 35, 47])) == "safe"


def test_diversity_numbers():
    same = np.tile(np.array([[1.0, 2.0, 3.0]]), (4, 1))
    assert np.isclose(bh.mean_offdiagonal(bh.cosine_similarity(same)), 1.0)
    v_same = np.tile(np.array([[0.5, 0.5, 0.0]]), (3, 1))
    v_diff = np.eye(3)
    assert bh.mean_pairwise_js(v_same) == 0.0 and np.isclose(bh.mean_pairwise_js(v_diff), 1.0)
    assert bh.behaviour_logdet(v_diff) > -0.5
    assert bh.behaviour_logdet(v_same) < -20


def test_risk_profile_on_known_returns():
    """The risk profile of hand-made episodes: CVaR 10 % is the mean of the worst tenth, the
    failure probability the share of failed episodes, the quantiles numpy's. The old bounds
    (cvar <= mean, 0 <= p <= 1) held for any input: a CVaR over the best tenth or a failure
    rate over the wrong axis passed them; here they fail."""
    returns = np.array([np.arange(1.0, 21.0), np.r_[np.full(18, 5.0), -100.0, -50.0]])
    failed = np.zeros((2, 20), bool)
    failed[1, 18:] = True
    b = bh.PolicyBehaviour(returns, np.full((2, 20), 7.0), failed, np.full((2, 4), 0.25))
    prof = bh.risk_profile(b, alpha=0.1)
    np.testing.assert_allclose(prof["cvar10"], [1.5, -75.0])
    np.testing.assert_allclose(prof["mean"], [10.5, (18 * 5 - 150) / 20])
    np.testing.assert_allclose(prof["failure_prob"], [0.0, 0.1])
    np.testing.assert_allclose(prof["q05"], np.quantile(returns, 0.05, axis=1))
    np.testing.assert_allclose(prof["path_length"], [7.0, 7.0])


def test_risk_profile_and_behaviour_summary(grid_run):
    model, result = grid_run
    idata = dg.to_inference_data(result, model)
    s = dg.behaviour_summary(idata, model, num_episodes=10, max_policies=30)
    assert 0 < s["retained"] <= 30
    prof = s["profile"]
    assert (prof["cvar10"] <= prof["mean"] + 1e-9).all() and (prof["q05"] <= prof["q95"]).all()
    assert s["shortest_paths"] == 8 and 0 <= s["distinct_shortest_paths"] <= 8
    assert s["behaviour"].visits.shape == (s["retained"], 16)
    np.testing.assert_allclose(s["behaviour"].visits.sum(1), 1.0)


def _right_then_down(policy):
    """A hand-built deterministic gridworld policy on coords: right until the last column,
    then down: 0 1 2 3 7 11 15 (6 moves, return 5), clear of the pit at 5."""
    (W1, b1), (W2, b2) = [(np.zeros_like(W), np.zeros_like(b)) for W, b in
                          policy.unflatten(np.zeros(policy.num_params, np.float32))]
    W1[1, 0], b1[0] = -1.0, 1.0  # h0 = 1 - col_scaled, 0 in the last column
    W2[0, 1], b2[1] = 60.0, -20.0  # right: 20 or more before the last column, -20 in it
    b2[2] = 10.0  # down: 10 everywhere (margins of 10 nats both ways)
    return np.concatenate([W1.ravel(), b1, W2.ravel(), b2]).astype(np.float32)


def test_final_policies_solved_goal_rate_and_path_kind():
    """final_policies on a known optimal policy and a stuck one: solved in mean and in the
    best episode, goal rate 1 vs 0, greedy path 6 moves "safe". Fails if the goal test read
    the wrong cell (e.g. the padded last observation) or the threshold were off by a move."""
    import jax

    from cameo_mcmc import models

    m = models.get("gridworld")
    good = _right_then_down(m.policy)
    stuck = np.zeros_like(good)
    stuck[-4] = 20.0  # always up: stays in row 0's first cell, never reaches the goal
    df = bh.final_policies(m, np.stack([good, stuck]), jax.random.key(0), 50)
    assert df["mean_return"].tolist() == [5.0, -50.0]
    assert df["solved_in_mean"].tolist() == [True, False]
    assert df["solved_best_episode"].tolist() == [True, False]
    assert df["goal_rate"].tolist() == [1.0, 0.0]
    assert df["greedy_moves"].tolist() == [6, -1] and df["greedy_path"].tolist() == ["safe", "no goal"]
    assert df.attrs["paths"][0] == (0, 1, 2, 3, 7, 11, 15)


def test_swing_reversals_count_swings_not_chatter():
    """A swing counts once it has come back ``band`` from its turning point: fails if chatter
    around a point (a car standing still) or a slow drift counted as reversals."""
    t = np.linspace(0, 3 * np.pi, 300)
    swing = -0.3 * np.sin(t) - 0.5  # left, right, left, right: three reversals
    assert bh._reversals(swing, 0.02) == (-1, 3)
    chatter = -0.5 + 0.005 * np.sign(np.sin(40 * t))
    assert bh._reversals(chatter, 0.02) == (0, 0)
    assert bh._reversals(np.linspace(-0.5, 0.5, 50), 0.02) == (1, 0)


def test_mountain_car_behaviours_of_hand_built_policies():
    """Bang-bang on the velocity's sign swings up and reaches the flag (a label L/R k); the
    opposite rule damps every swing and never does ("stuck")."""
    import jax.numpy as jnp

    import cameo_mcmc as cm
    from cameo_mcmc import models

    model = models.get("mountaincar-continuous")

    def make(gain):
        net = cm.NetworkPolicy(lambda p, o: p["g"] * jnp.tanh(100.0 * o[1:2]), {"g": jnp.ones(1)}, 2, 1)
        return cm.GaussianPolicy.for_env(model.env, network=net), np.array([gain], np.float32)

    pump, theta = make(3.0)
    damp, theta_damp = make(-3.0)
    (label,) = bh.continuous_behaviour(type(model)(**{**model.__dict__, "policy": pump}), theta[None])
    assert label[0] in "LR" and label != "stuck"
    (label,) = bh.continuous_behaviour(type(model)(**{**model.__dict__, "policy": damp}), theta_damp[None])
    assert label == "stuck"


def test_path_kinds_and_the_comparison_rows_path_shares(cliff_mcwm_run):
    """The cliff's edge path, a safe path and a path that stops short are "edge", "safe" and
    "none"; the comparison row's shares are those of the retained policies' greedy paths and its
    chains at the goal those of the final policies (fails if a path that misses the goal were
    counted as safe, or the shares were taken over the chains instead of the retained draws)."""
    from cameo_mcmc import diagnostics
    from cameo_mcmc.diagnostics.comparison import comparison_row
    from cameo_mcmc.diagnostics.retained import behaviour_summary

    model, result = cliff_mcwm_run
    env = model.env
    edge = (36, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 47)
    safe = (36, 24, 12, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 23, 35, 47)
    assert bh.path_kinds(env, [edge, safe, edge[:5], ()]) == ["edge", "safe", "none", "none"]
    idata = diagnostics.to_inference_data(result, model)
    s = behaviour_summary(idata, model)
    row = comparison_row(idata, model, summary=s)
    kinds = bh.path_kinds(env, s["paths"])
    assert row["edge_share"] == kinds.count("edge") / len(kinds)
    assert row["safe_share"] == kinds.count("safe") / len(kinds)
    finals = bh.greedy_paths(env, model.policy, np.asarray(idata.posterior["theta"].values[:, -1]))
    assert row["chains_at_goal"] == f"{sum(p[-1] == env.goal for p in finals)}/2"
