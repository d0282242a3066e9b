"""The retained policies of a run: which draws count, what they do on fresh episodes, where the
chains' final policies end (the report's, the comparison table's and the CLI's numbers)."""

from __future__ import annotations

from typing import Any

import jax
import numpy as np
import pandas as pd

from cameo_mcmc.envs.grids import GridWorld

from . import behaviour as bh


def default_burn_in(idata) -> float:
    """The fraction of the posterior's draws discarded before the retained policies: none after
    CAMEO's exploration phase (that phase was the burn-in) or of a tempered SMC run (its draws
    are the final particles), else the first half."""
    if "smc_levels" in idata.groups():
        return 0.0
    return 0.0 if int(idata.posterior.attrs.get("exploration_steps", 0)) else 0.5


def behaviour_summary(idata, model, *, num_episodes: int = 100, max_policies: int = 100,
                      burn_in: float | None = None, seed: int = 0) -> dict[str, Any]:
    """Numbers on the retained policies (accepted points after ``burn_in``, default
    ``default_burn_in``): how many, the solved fraction, mean return, cosine similarity,
    behavioural diversity, risk, paths."""
    burn_in = default_burn_in(idata) if burn_in is None else burn_in
    positions = idata.posterior["theta"].values
    accepted = idata.sample_stats["is_accepted"].values
    kept = bh.retained(positions, accepted, burn_in, max_policies)
    out: dict[str, Any] = {"retained": int(len(kept)),
                           "retained_total": int(accepted[:, int(burn_in * accepted.shape[1]):].sum())}
    if len(kept) == 0:
        return out
    b = bh.evaluate_policies(model, kept, jax.random.key(seed), num_episodes)
    solved = np.asarray(model.solved(b.returns))
    sim = bh.cosine_similarity(kept)
    prof = bh.risk_profile(b)
    out.update(
        thetas=kept, behaviour=b, solved=solved, similarity=sim, profile=prof,
        solved_fraction=float(solved.mean()), mean_return=float(b.returns.mean()),
        mean_cosine=bh.mean_offdiagonal(sim), js_distance=bh.mean_pairwise_js(b.visits),
        behaviour_logdet=bh.behaviour_logdet(b.visits), cvar10=float(prof["cvar10"].mean()),
        failure_prob=float(prof["failure_prob"].mean()), path_length=float(prof["path_length"].mean()),
    )
    if isinstance(model.env, GridWorld):
        paths = bh.greedy_paths(model.env, model.policy, kept)
        moves, n_shortest = bh.count_shortest_paths(model.env)
        at_goal = [p for p in paths if p[-1] == model.env.goal]
        optimal = {p for p in at_goal if len(p) - 1 <= moves + 1}
        shortest = {p for p in at_goal if len(p) - 1 == moves}
        out.update(
            paths=paths, shortest_moves=moves, shortest_paths=n_shortest,
            distinct_goal_paths=len(set(at_goal)), distinct_optimal_paths=len(optimal),
            distinct_shortest_paths=len(shortest),
            path_risk={"edge": sum(bh.path_risk(model.env, p) == "edge" for p in set(at_goal)),
                       "safe": sum(bh.path_risk(model.env, p) == "safe" for p in set(at_goal))},
        )
    return out


def chain_finals(idata, model, *, num_episodes: int = 100, seed: int = 0) -> pd.DataFrame:
    """Each chain's final policy on ``num_episodes`` fresh episodes
    (``behaviour.final_policies``): solved in mean and in its best episode, goal rate, path."""
    final = idata.posterior["theta"].values[:, -1]
    df = bh.final_policies(model, final, jax.random.fold_in(jax.random.key(seed), 99), num_episodes)
    df.index.name = "chain"
    return df


def goal_paths_table(env, paths) -> pd.DataFrame:
    """Distinct greedy paths that end on the goal: moves, edge/safe, how many policies take
    each, and the cells (gymnasium numbering)."""
    at_goal = [tuple(p) for p in paths if p and p[-1] == env.goal]
    rows = [{"moves": len(p) - 1, "kind": bh.path_risk(env, p), "policies": at_goal.count(p),
             "cells": " ".join(map(str, p))} for p in sorted(set(at_goal), key=lambda p: (len(p), p))]
    return pd.DataFrame(rows, columns=["moves", "kind", "policies", "cells"])
