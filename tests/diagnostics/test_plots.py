"""Figures and reports of degenerate chains: constant traces, one draw, one chain, every
proposal rejected, NaN estimates, a spread below float resolution. Each figure draws or
says why it cannot; nothing raises and no library warning is printed."""

import warnings

import matplotlib.pyplot as plt
import numpy as np
import pytest

from cameo_mcmc import diagnostics as dg
from cameo_mcmc.diagnostics import plots


def _degenerate(idata, case: str):
    idata = idata.copy()
    post, stats = idata.posterior, idata.sample_stats
    if case == "one draw":
        return idata.isel(draw=[0])
    if case == "one chain":
        return idata.isel(chain=[0])
    if case in ("constant", "all rejected"):  # every chain at one point (and every draw there)
        for name in post.data_vars:
            post[name].values[:] = post[name].values[:1, :1]
    if case == "all rejected":
        stats["is_accepted"].values[:] = False
    if case == "NaN estimates":
        post["log_utility"].values[:, ::2] = np.nan
        post["mean_return"].values[:] = np.nan
    if case == "below float resolution":
        post["mean_return"].values[:] = 5.0
        post["mean_return"].values[:, ::3] = np.nextafter(np.float32(5.0), np.float32(6.0))
    return idata


CASES = ["constant", "one draw", "one chain", "all rejected", "NaN estimates", "below float resolution"]


@pytest.mark.parametrize("case", CASES)
def test_trace_and_autocorrelation_draw_or_say_why(grid_run, case):
    """ArviZ's KDE raised on these (a constant trace, a range below float resolution: 'Too
    many bins for data range') and warned on the others; ours draws a panel per scalar."""
    model, result = grid_run
    idata = _degenerate(dg.to_inference_data(result, model), case)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for make in (plots.trace, plots.autocorrelation, plots.chain_curves):
            fig = make(idata)
            assert fig.axes
            plt.close(fig)
    if case in ("constant", "all rejected"):
        assert plots.drawable(idata.posterior["mean_return"].values).startswith("constant")
    if case == "one draw":
        assert "1 draw" in plots.drawable(idata.posterior["mean_return"].values)


@pytest.mark.parametrize("case", ["constant", "one draw", "all rejected", "NaN estimates"])
def test_report_of_a_degenerate_run_is_written(grid_run, case, tmp_path):
    """The whole report is written for a degenerate run, and says what it could not draw
    instead of failing (a report that died on one figure lost the run's other sections)."""
    model, result = grid_run
    idata = _degenerate(dg.to_inference_data(result, model), case)
    path = dg.report(idata, tmp_path / "report.html", num_episodes=4, max_policies=8)
    text = open(path, encoding="utf-8").read()
    assert "<h2>Convergence (ArviZ)</h2>" in text and "Final policy of each chain" in text
    assert "<img" in text and "could not be built" not in text


def test_a_failing_figure_is_a_note_not_a_lost_report(grid_run, tmp_path, monkeypatch):
    """A figure that raises becomes a note naming it; the rest of the report is written."""
    model, result = grid_run
    idata = dg.to_inference_data(result, model)

    def broken(idata):
        raise ValueError("Too many bins for data range")

    monkeypatch.setattr(plots, "trace", broken)
    text = open(dg.report(idata, tmp_path / "r.html", num_episodes=4, max_policies=8), encoding="utf-8").read()
    assert "Not drawn: Trace of the per-draw scalars (ValueError: Too many bins" in text
    assert "Autocorrelation" in text and "Retained policies" in text


def test_the_figures_draw_the_chains_own_values(grid_run):
    """The trace's line of chain c is chain c's draws of the scalar, and the curves' count of
    retained theta is chain c's cumulative acceptances: fails if a figure mixed chains, dropped
    draws or plotted another variable under a scalar's title."""
    model, result = grid_run
    idata = dg.to_inference_data(result, model)
    fig = plots.trace(idata, var_names=["mean_return"])
    lines = fig.axes[1].get_lines()
    want = idata.posterior["mean_return"].values
    assert len(lines) == want.shape[0] and "mean_return" in fig.axes[1].get_title()
    for c, line in enumerate(lines):
        np.testing.assert_allclose(line.get_ydata(), want[c])
    plt.close(fig)
    fig = plots.chain_curves(idata)
    counts = fig.axes[1].get_lines()
    accepted = idata.sample_stats["is_accepted"].values
    for c, line in enumerate(counts):
        np.testing.assert_array_equal(line.get_ydata(), np.cumsum(accepted[c]))
    current = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("chain")]
    for c, line in enumerate(current):
        np.testing.assert_allclose(line.get_ydata(), idata.posterior["mean_return"].values[c])
    plt.close(fig)
