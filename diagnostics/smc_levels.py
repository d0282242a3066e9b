"""A tempered SMC run's levels (``sampling.smc_driver``; InferenceData's ``smc_levels`` group):
the table the summary prints and the figure the report draws."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

KIND_NAMES = {0: "level", 1: "more episodes", 2: "final moves"}


def levels_table(idata) -> pd.DataFrame:
    """One row per population: its levels, episode growths and final rounds, the last level's
    temperature, acceptance and distinct particles, its log-evidence and env steps."""
    levels = idata.smc_levels
    evidence = json.loads(idata.posterior.attrs.get("log_evidence", "[]"))
    rows = []
    for c in range(levels.sizes["chain"]):
        kind = levels["kind"].values[c]
        n = int(np.sum(kind >= 0))
        last = n - 1
        moved = kind[:n] == 0
        rows.append(dict(
            population=c, levels=int(np.sum(kind == 0)), growths=int(np.sum(kind == 1)),
            final_rounds=int(np.sum(kind == 2)), episodes=int(levels["num_episodes"].values[c, last]),
            temperature=float(levels["temperature"].values[c, last]),
            level_acceptance_min=float(np.min(levels["acceptance_rate"].values[c, :n][moved])) if moved.any()
            else float("nan"),
            last_acceptance=float(levels["acceptance_rate"].values[c, last]),
            distinct=int(levels["distinct"].values[c, last]),
            log_evidence=float(evidence[c]) if c < len(evidence) else float("nan"),
            env_steps=int(np.sum(np.maximum(levels["env_steps"].values[c, :n], 0)))))
    return pd.DataFrame(rows).set_index("population")


def levels_figure(idata):
    """Temperature, acceptance and ESS share by step, one line per population."""
    levels = idata.smc_levels
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.4))
    for c in range(levels.sizes["chain"]):
        kind = levels["kind"].values[c]
        n = int(np.sum(kind >= 0))
        x = np.arange(n)
        axes[0].plot(x, levels["temperature"].values[c, :n], label=f"population {c}")
        axes[1].plot(x, levels["acceptance_rate"].values[c, :n])
        axes[2].plot(x, levels["ess"].values[c, :n])
    axes[0].set_yscale("log")
    axes[0].set_title("temperature T / lambda")
    axes[1].set_title("MH acceptance of the level's moves")
    axes[2].set_title("incremental weights' ESS / M")
    for ax in axes:
        ax.set_xlabel("step (levels, episode growths, final moves)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig
