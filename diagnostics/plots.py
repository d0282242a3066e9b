"""Figures: ArviZ's trace and autocorrelation, and the paper's Figs. 1-5 (matplotlib)."""

from __future__ import annotations

import arviz as az
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .summary import scalar_names  # noqa: E402


def trace(idata, var_names=None):
    names = var_names or [n for n in scalar_names(idata) if not n.startswith("eval_solved")][:4]
    axes = az.plot_trace(idata, var_names=names, compact=True, show=False)
    fig = np.asarray(axes).ravel()[0].figure
    fig.set_size_inches(10, 2.2 * len(names))
    fig.tight_layout()
    return fig


def autocorrelation(idata, var_names=None, max_lag=100):
    names = var_names or scalar_names(idata)[:3]
    max_lag = min(max_lag, idata.posterior.sizes["draw"] - 1)
    axes = az.plot_autocorr(idata, var_names=names, combined=True, max_lag=max_lag, show=False,
                            figsize=(10, 2.5))
    fig = np.asarray(axes).ravel()[0].figure
    fig.tight_layout()
    return fig


def chain_curves(idata):
    """Paper Figs. 1 and 3: the return of every new theta (proposal), the current policy's
    return, the count of retained theta over steps and, for CAMEO, the prediction error."""
    post, stats = idata.posterior, idata.sample_stats
    has_err = "curiosity_error" in post
    nrows = 2 + has_err
    fig, axes = plt.subplots(nrows, 1, figsize=(10, 2.6 * nrows), sharex=True)
    steps = post.draw.values
    for c in post.chain.values:
        axes[0].plot(steps, stats["proposal_mean_return"].sel(chain=c), ".", ms=2, alpha=0.35,
                     color=f"C{c % 10}")
        axes[0].plot(steps, post["mean_return"].sel(chain=c), lw=1.2, color=f"C{c % 10}",
                     label=f"chain {c}")
        axes[1].plot(steps, np.cumsum(stats["is_accepted"].sel(chain=c).values), color=f"C{c % 10}")
        if has_err:
            axes[2].plot(steps, post["curiosity_error"].sel(chain=c), lw=1, color=f"C{c % 10}")
    axes[0].set_ylabel("mean return")
    axes[0].set_title("return of every new theta (dots) and of the current policy (lines)")
    axes[0].legend(loc="lower right", fontsize=7, ncol=4)
    axes[1].set_ylabel("retained theta")
    axes[1].set_title("count of retained (accepted) theta over steps")
    if has_err:
        axes[2].set_ylabel("prediction error L")
        axes[2].set_title("curiosity prediction error of the current policy")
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
