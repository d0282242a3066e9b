"""The comparison table: one row per run at a shared env-step budget (``cameo-mcmc run``'s
baselines, ``cameo-mcmc compare``), the report's "Same env-step budget" section."""

from __future__ import annotations

import numpy as np
import pandas as pd

from cameo_mcmc.envs.grids import GridWorld

from . import behaviour as bh
from .best_policies import validated_best
from .retained import behaviour_summary, default_burn_in
from .summary import acceptance, undefined_is_nan

COLUMNS = ["model", "kernel", "env_steps", "solved_fraction", "mean_return", "validated_best_return",
           "ess_per_1k_steps", "max_rhat", "acceptance", "mean_cosine", "distinct_optimal_paths",
           "edge_share", "safe_share", "chains_at_goal", "wall_s"]


def comparison_row(idata, model, *, seed: int = 0, summary: dict | None = None) -> dict:
    """One row of the comparison table for a run: solved fraction of retained policies,
    mean return (second half), bulk ESS of the return per 1,000 env steps, max R-hat of the
    scalars, acceptance, mean cosine similarity, distinct optimal greedy paths, wall time, and
    the validated best retained policy's mean return (``validated_best``). On a grid with
    hazards (the cliff) also the target's proportions of the paths: the retained policies'
    greedy paths on the edge and on a safe path (the rest reach no goal), and how many chains'
    final policies reach the goal (``chains_at_goal``)."""
    import arviz as az

    s = summary if summary is not None else behaviour_summary(idata, model, seed=seed)
    names = [n for n in ("mean_return", "log_utility") if n in idata.posterior]
    with undefined_is_nan():
        rhat = az.rhat(idata.posterior[names])
        ess = float(az.ess(idata.posterior[["mean_return"]], method="bulk")["mean_return"])
    # Env steps of the draws, plus a parallel-tempering run's ladder adaptation.
    steps = int(idata.sample_stats["env_steps"].values.sum()) + int(idata.posterior.attrs.get("adaptation_env_steps", 0))
    smc = "smc_levels" in idata.groups()  # draws are a population's final particles: all of them count
    half = 0 if smc else idata.posterior.sizes["draw"] // 2
    best = validated_best(idata, model, seed=seed, per_path=False, burn_in=default_burn_in(idata))
    return {
        "model": model.name, "kernel": idata.posterior.attrs.get("kernel"), "env_steps": steps,
        "solved_fraction": s.get("solved_fraction", 0.0),
        "mean_return": float(idata.posterior["mean_return"].values[:, half:].mean()),
        # the best retained draw, chosen on fresh episodes and scored on others (best_policies)
        "validated_best_return": float(best["validated_mean"].iloc[0]) if len(best) else float("nan"),
        "ess_per_1k_steps": ess / steps * 1000,
        "max_rhat": float(max(float(rhat[n]) for n in names)),
        "acceptance": float(acceptance(idata).mean()),
        "mean_cosine": s.get("mean_cosine", float("nan")),
        "distinct_optimal_paths": s.get("distinct_optimal_paths", float("nan")),
        **_path_columns(idata, model, s),
        "wall_s": float(idata.posterior.attrs.get("wall_time_s", float("nan"))),
    }


def _path_columns(idata, model, summary: dict) -> dict:
    """The cliff's edge and safe shares of the retained policies and the chains at the goal."""
    env = model.env
    if not isinstance(env, GridWorld) or not env.hazards or "paths" not in summary:
        return {}
    kinds = bh.path_kinds(env, summary["paths"])
    final = np.asarray(idata.posterior["theta"].values[:, -1], np.float32)
    at_goal = [p[-1] == env.goal for p in bh.greedy_paths(env, model.policy, final)]
    return {"edge_share": kinds.count("edge") / len(kinds), "safe_share": kinds.count("safe") / len(kinds),
            "chains_at_goal": f"{sum(at_goal)}/{len(at_goal)}"}


def comparison_table(rows: list[dict]) -> pd.DataFrame:
    """The rows as a table, in ``COLUMNS`` order (those the first row has)."""
    return pd.DataFrame(rows)[[c for c in COLUMNS if c in rows[0]]]
