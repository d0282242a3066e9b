"""Figures: ArviZ's trace and autocorrelation, and the paper's Figs. 1-5 (matplotlib)."""

from __future__ import annotations

import arviz as az
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .summary import scalar_names, undefined_is_nan  # noqa: E402


def drawable(values: np.ndarray) -> str | None:
    """Why a per-draw scalar ``[chain, draw]`` cannot be drawn as a density or an
    autocorrelation (None when it can): too few draws, no finite value, or one constant."""
    v = np.asarray(values, np.float64)
    finite = v[np.isfinite(v)]
    if v.shape[-1] < 2:
        return f"{v.shape[-1]} draw per chain"
    if finite.size == 0:
        return "no finite value"
    if np.ptp(finite) == 0.0:
        return f"constant at {finite[0]:.4g}"
    return None


def _density(ax, values: np.ndarray, name: str) -> None:
    """A histogram of the finite draws per chain, or the reason there is none."""
    why = drawable(values)
    if why is not None:
        ax.text(0.5, 0.5, f"{name}: {why}", ha="center", va="center", transform=ax.transAxes, fontsize=9)
        ax.set_yticks([])
        return
    finite = values[np.isfinite(values)]
    edges = np.histogram_bin_edges(finite, bins=min(30, max(1, len(np.unique(finite)))))
    for c, row in enumerate(values):
        row = row[np.isfinite(row)]
        if row.size:
            ax.hist(row, bins=edges, histtype="step", density=True, color=f"C{c % 10}")
    ax.set_yticks([])


def with_exploration(idata, group: str, name: str) -> tuple[np.ndarray, np.ndarray, int]:
    """(steps, values [chain, step], E) of ``name`` over the whole run: CAMEO's exploration
    phase (the ``warmup_`` group, steps 0..E-1) then the retained draws; E = 0 without one."""
    post = idata[group]
    warm = f"warmup_{group}"
    if warm in idata.groups() and name in idata[warm]:
        w = idata[warm][name].values
        return (np.concatenate([idata[warm].draw.values, post.draw.values]),
                np.concatenate([w, post[name].values], axis=1), w.shape[1])
    return post.draw.values, post[name].values, 0


def _mark_exploration(ax, explore: int) -> None:
    if explore:
        ax.axvspan(0, explore, color="0.9", zorder=0)
        ax.axvline(explore, color="0.4", lw=0.8, ls="--")


def trace(idata, var_names=None):
    """The trace of the per-draw scalars (chains in colour) and a histogram of each: drawn for
    any chains (one draw, one chain, constant or non-finite values say so in the panel). CAMEO's
    exploration phase is drawn shaded before the retained draws; the histograms are the
    retained draws'."""
    names = var_names or [n for n in scalar_names(idata) if not n.startswith("eval_solved")][:4]
    fig, axes = plt.subplots(max(1, len(names)), 2, figsize=(10, 2.2 * max(1, len(names))),
                             squeeze=False, gridspec_kw={"width_ratios": [1, 2.2]})
    for (left, right), name in zip(axes, names):
        values = np.asarray(idata.posterior[name].values, np.float64)
        _density(left, values, name)
        left.set_title(name, fontsize=9)
        steps, whole, explore = with_exploration(idata, "posterior", name)
        _mark_exploration(right, explore)
        for c, row in enumerate(np.asarray(whole, np.float64)):
            right.plot(steps, row, lw=0.8, color=f"C{c % 10}")
        right.set_title(name + (f" (shaded: exploration phase, steps 0-{explore - 1})" if explore else ""),
                        fontsize=9)
    fig.tight_layout()
    return fig


def autocorrelation(idata, var_names=None, max_lag=100):
    """ArviZ's autocorrelation (chains combined) of the scalars that have one; the others are
    named in the figure with the reason (``drawable``)."""
    names = var_names or scalar_names(idata)[:3]
    ok = [n for n in names if drawable(idata.posterior[n].values) is None]
    skipped = {n: drawable(idata.posterior[n].values) for n in names if n not in ok}
    max_lag = min(max_lag, idata.posterior.sizes["draw"] - 1)
    if ok and max_lag >= 1:
        with undefined_is_nan():
            axes = az.plot_autocorr(idata, var_names=ok, combined=True, max_lag=max_lag, show=False,
                                    figsize=(10, 2.5))
        fig = np.asarray(axes).ravel()[0].figure
    else:
        fig, ax = plt.subplots(figsize=(10, 1.2))
        ax.axis("off")
    if skipped:
        fig.suptitle("no autocorrelation for " + "; ".join(f"{n} ({w})" for n, w in skipped.items()),
                     fontsize=9, y=0.02, va="bottom")
    fig.tight_layout()
    return fig


def chain_curves(idata):
    """Paper Figs. 1 and 3: the return of every new theta (proposal), the current policy's
    return, the count of retained theta over steps and, for CAMEO, the prediction error."""
    post = idata.posterior
    has_err = "curiosity_error" in post
    nrows = 2 + has_err
    fig, axes = plt.subplots(nrows, 1, figsize=(10, 2.6 * nrows), sharex=True)
    steps, proposals, explore = with_exploration(idata, "sample_stats", "proposal_mean_return")
    current = with_exploration(idata, "posterior", "mean_return")[1]
    accepted = with_exploration(idata, "sample_stats", "is_accepted")[1]
    error = with_exploration(idata, "posterior", "curiosity_error")[1] if has_err else None
    for ax in axes:
        _mark_exploration(ax, explore)
    for c in post.chain.values:
        axes[0].plot(steps, proposals[c], ".", ms=2, alpha=0.35, color=f"C{c % 10}")
        axes[0].plot(steps, current[c], lw=1.2, color=f"C{c % 10}", label=f"chain {c}")
        axes[1].plot(steps, np.cumsum(accepted[c]), color=f"C{c % 10}")
        if has_err:
            axes[2].plot(steps, error[c], lw=1, color=f"C{c % 10}")
    axes[0].set_ylabel("mean return")
    axes[0].set_title("return of every new theta (dots) and of the current policy (lines)")
    axes[0].legend(loc="lower right", fontsize=7, ncol=4)
    axes[1].set_ylabel("retained theta")
    axes[1].set_title("count of retained (accepted) theta over steps")
    if has_err:
        axes[2].set_ylabel("curiosity term")
        axes[2].set_title("curiosity term of the current policy (Phi's L or the novelty B)"
                          + (f"; shaded: exploration, steps 0-{explore - 1}" if explore else ""), fontsize=10)
    axes[-1].set_xlabel("MH step")
    fig.tight_layout()
    return fig


def cosine_heatmap(sim: np.ndarray, title="cosine similarity of retained theta"):
    """Paper Figs. 2 and 4."""
    fig, ax = plt.subplots(figsize=(5, 4.2))
    im = ax.imshow(sim, vmin=-1, vmax=1, cmap="RdBu_r")
    fig.colorbar(im, ax=ax)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("retained policy")
    ax.set_ylabel("retained policy")
    fig.tight_layout()
    return fig


def visitation_heatmap(env, visits: np.ndarray, n_policies: int, paths=None):
    """Paper Fig. 5: state-visitation frequency aggregated over retained policies (grids)."""
    freq = visits.mean(0).reshape(env.nrows, env.ncols)
    fig, ax = plt.subplots(figsize=(max(4, env.ncols * 0.6), max(2.5, env.nrows * 0.7)))
    im = ax.imshow(freq, cmap="Blues")
    fig.colorbar(im, ax=ax, fraction=0.03)
    for h in env.hazards:
        r, c = divmod(h, env.ncols)
        ax.add_patch(plt.Rectangle((c - 0.5, r - 0.5), 1, 1, fill=False, hatch="xx", color="red", lw=0))
    for cell, label in ((env.start, "S"), (env.goal, "G")):
        r, c = divmod(cell, env.ncols)
        ax.text(c, r, label, ha="center", va="center", color="darkred", fontweight="bold")
    ax.set_title(f"state-visitation frequency over {n_policies} retained policies", fontsize=10)
    ax.set_xticks(range(env.ncols))
    ax.set_yticks(range(env.nrows))
    fig.tight_layout()
    return fig


def plane_visitation_heatmap(env, visits: np.ndarray, n_policies: int):
    """The same over a continuous state: the visitation of ``behaviour.state_plane``'s two
    coordinates (8 x 8 bins), aggregated over the retained policies."""
    from .behaviour import state_plane

    _, ranges, names = state_plane(env)
    bins = int(round(np.sqrt(visits.shape[1])))
    freq = visits.mean(0).reshape(bins, bins).T  # rows: the second coordinate
    fig, ax = plt.subplots(figsize=(5, 3.6))
    im = ax.imshow(freq, cmap="Blues", origin="lower", aspect="auto",
                   extent=(*ranges[0], *ranges[1]))
    fig.colorbar(im, ax=ax, fraction=0.04)
    ax.set(xlabel=names[0], ylabel=names[1])
    ax.set_title(f"state-visitation frequency over {n_policies} retained policies", fontsize=10)
    fig.tight_layout()
    return fig


def risk_scatter(profile: dict):
    """Each retained policy's mean return against its CVaR at 10 % and its path length."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    axes[0].scatter(profile["cvar10"], profile["mean"], s=10, c=profile["failure_prob"],
                    cmap="Reds", vmin=0, vmax=1)
    axes[0].set_xlabel("CVaR 10 % of the return")
    axes[0].set_ylabel("mean return")
    axes[0].set_title("risk profile (colour: failure probability)", fontsize=10)
    axes[1].scatter(profile["path_length"], profile["mean"], s=10)
    axes[1].set_xlabel("mean episode length")
    axes[1].set_ylabel("mean return")
    axes[1].set_title("speed against return", fontsize=10)
    fig.tight_layout()
    return fig
