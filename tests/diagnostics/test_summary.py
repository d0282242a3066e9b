"""The convergence summaries against independent references: AR(1) chains whose ESS is known
in closed form, chains stuck at different levels, and constant traces."""

import arviz as az
import numpy as np
import pytest

from cameo_mcmc import diagnostics as dg


def _ar1(rho: float, chains: int, draws: int, seed: int, offsets=None) -> np.ndarray:
    """Stationary AR(1) chains x_t = rho x_{t-1} + sqrt(1 - rho^2) e_t (unit variance): the
    ESS of the mean is draws * (1 - rho) / (1 + rho) per chain."""
    rng = np.random.default_rng(seed)
    x = np.empty((chains, draws))
    x[:, 0] = rng.standard_normal(chains)
    e = rng.standard_normal((chains, draws)) * np.sqrt(1 - rho**2)
    for t in range(1, draws):
        x[:, t] = rho * x[:, t - 1] + e[:, t]
    return x + (0.0 if offsets is None else np.asarray(offsets)[:, None])


def _idata(**scalars):
    first = next(iter(scalars.values()))
    theta = np.stack([first, first * 0.5], axis=-1)
    return az.from_dict(posterior={"theta": theta, **scalars}, dims={"theta": ["param"]})


@pytest.mark.parametrize("rho", [0.0, 0.8])
def test_bulk_ess_and_rhat_of_ar1_chains(rho):
    """On 4 AR(1) chains of 4000 draws the bulk ESS is within 20 % of 4 * 4000 (1 - rho) / (1 + rho)
    and R-hat is below 1.01; the table flags nothing at rho = 0. A summary that read the wrong
    variable, lost the chain axis (ESS of one chain) or swapped chain and draw fails."""
    x = _ar1(rho, 4, 4000, seed=1)
    table = dg.summary_table(_idata(mean_return=x))
    want = 4 * 4000 * (1 - rho) / (1 + rho)
    assert abs(table.loc["mean_return", "ess_bulk"] / want - 1) < 0.2, table.loc["mean_return"]
    assert table.loc["mean_return", "r_hat"] < 1.01
    assert table.loc["mean_return", "ess_tail"] > 0.3 * want
    if rho == 0.0:
        assert table.loc["mean_return", "flag"] == ""


def test_chains_at_different_levels_are_flagged():
    """Two chains 3 sd apart: R-hat far above 1.01 and the flag says so (the README's main job
    with half its chains on a plateau is this case)."""
    x = _ar1(0.5, 4, 1000, seed=2, offsets=[0.0, 0.0, 3.0, 3.0])
    table = dg.summary_table(_idata(mean_return=x))
    assert table.loc["mean_return", "r_hat"] > 1.5
    assert "R-hat" in table.loc["mean_return", "flag"]
    spread = dg.theta_spread(_idata(mean_return=x))
    assert spread.loc["r_hat", "max"] > 1.5


def test_theta_spread_thins_long_chains_over_their_whole_length():
    """Chains longer than ``max_draws`` are diagnosed on every k-th draw of the whole run: two
    chains that move 3 sd away only in the second half still flag R-hat, and the bulk ESS of
    AR(1) chains stays near the full chains' (k draws apart are nearly independent at rho =
    0.99). Fails if the thinning took a prefix of the draws, or dropped a chain."""
    x = _ar1(0.99, 4, 6000, seed=5)
    x[2:, 3000:] += 3.0
    spread = dg.theta_spread(_idata(mean_return=x), max_draws=2000)
    assert spread.attrs["thinned_by"] == 3 and spread.loc["r_hat", "min"] > 1.3
    y = _ar1(0.99, 4, 6000, seed=6)
    full = dg.theta_spread(_idata(mean_return=y), max_draws=None)
    thin = dg.theta_spread(_idata(mean_return=y), max_draws=2000)
    assert full.attrs["thinned_by"] == 1
    assert 0.7 < thin.loc["ess_bulk", "median"] / full.loc["ess_bulk", "median"] < 1.2


def test_a_constant_trace_is_undefined_not_an_error():
    """A deterministic policy's return is one constant: R-hat and ESS are undefined (NaN),
    without a warning printed and without failing the table for the other scalars."""
    import warnings

    x = _ar1(0.0, 2, 200, seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        table = dg.summary_table(_idata(mean_return=np.full((2, 200), -13.0), log_utility=x))
    assert np.isnan(table.loc["mean_return", "r_hat"])
    assert np.isfinite(table.loc["log_utility", "r_hat"])


def test_moving_target_note(grid_run):
    """CAMEO with a learning Phi says its target moves next to its R-hat."""
    model, result = grid_run
    assert "moves" in dg.moving_target_note(dg.to_inference_data(result, model))
