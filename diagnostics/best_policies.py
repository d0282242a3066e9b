"""The best policies a run found, chosen on one set of fresh episodes and scored on another.

A sampler's draws are the posterior; a user also wants the best policy it visited. Picking the
draw with the best mean over some episodes and quoting that mean overstates it (the winner's
curse: the maximum of many noisy means). ``validated_best`` picks on ``num_episodes`` fresh
episodes of every candidate (the accepted draws after ``burn_in``, thinned to
``max_candidates``) and reports the pick's mean return on ``num_episodes`` *other* fresh
episodes, with a 95 % interval; on the grids one pick per greedy path to the goal. The two
sets of episodes draw from independent keys, neither the chains' nor the final-policy table's.
It sits beside the final policies and the draws, never in their place.
"""

from __future__ import annotations

import jax
import numpy as np
import pandas as pd

from cameo_mcmc.envs.grids import GridWorld

from . import behaviour as bh

__all__ = ["validated_best"]

SELECTION, VALIDATION, FINALS = 7001, 7002, 7003  # fold_in tags of the evaluation streams


def validated_best(idata, model, *, num_episodes: int = 100, burn_in: float = 0.5, max_candidates: int = 200,
                   seed: int = 0, per_path: bool | None = None, finalists: int = 1,
                   finalist_episodes: int | None = None) -> pd.DataFrame:
    """The run's best retained policies, selected and validated on separate fresh episodes.

    Parameters
    ----------
    idata : arviz.InferenceData
        A run (``to_inference_data``); its ``posterior.theta`` and ``sample_stats.is_accepted``.
    model : Model
        The run's model.
    num_episodes : int
        Episodes of each candidate in the selection, and of each pick in the validation.
    burn_in : float
        The fraction of the draws left out of the candidates.
    max_candidates : int
        The accepted draws after ``burn_in``, evenly thinned to this many.
    seed : int
        The evaluation key: ``fold_in(key(seed), 7001)`` selects, ``fold_in(key(seed), 7002)``
        validates.
    per_path : bool, optional
        One pick per greedy path that reaches the goal (default on the grids) or one in all.
    finalists : int
        Without ``per_path``: the best ``finalists`` of the selection are scored on
        ``finalist_episodes`` (default ``4 * num_episodes``) more episodes of a third stream,
        and the pick is the best of them on those (1: the selection's best).
    finalist_episodes : int, optional
        See ``finalists``.

    Returns
    -------
    pandas.DataFrame
        One row per pick, best selection mean first: ``chain``, ``draw``, ``selection_mean``
        (biased up: the maximum), ``validated_mean`` with ``validated_low`` / ``validated_high``
        (mean +- 1.96 standard errors over the validation episodes), ``validated_solved``
        (``model.solved`` on them) and on the grids ``path`` and its kind (edge/safe).
    """
    grid = isinstance(model.env, GridWorld)
    per_path = grid if per_path is None else bool(per_path)
    chain, draw = bh.retained_index(idata.sample_stats["is_accepted"].values, burn_in, max_candidates)
    columns = ["chain", "draw", "selection_mean", "validated_mean", "validated_low", "validated_high",
               "validated_solved"] + (["path", "kind"] if grid else [])
    if len(chain) == 0:
        return pd.DataFrame(columns=columns)
    thetas = np.asarray(idata.posterior["theta"].values, np.float32)[chain, draw]
    key = jax.random.key(seed)
    chosen = bh.evaluate_policies(model, thetas, jax.random.fold_in(key, SELECTION), num_episodes).returns.mean(1)
    order = np.argsort(-chosen, kind="stable")
    paths = bh.greedy_paths(model.env, model.policy, thetas) if grid else None
    if per_path:
        firsts: dict = {}
        for i in order:
            p = tuple(paths[i])
            if p and p[-1] == model.env.goal and p not in firsts:
                firsts[p] = i
        picks = np.asarray(list(firsts.values()), int)
    elif finalists > 1:  # the selection's best few, raced on more episodes of their own stream
        top = order[:finalists]
        more = bh.evaluate_policies(model, thetas[top], jax.random.fold_in(key, FINALS),
                                    finalist_episodes or 4 * num_episodes).returns.mean(1)
        picks = top[np.argsort(-more, kind="stable")[:1]]
    else:
        picks = order[:1]
    if len(picks) == 0:
        return pd.DataFrame(columns=columns)
    val = bh.evaluate_policies(model, thetas[picks], jax.random.fold_in(key, VALIDATION), num_episodes).returns
    mean = val.mean(1)
    se = val.std(1, ddof=1) / np.sqrt(val.shape[1]) if val.shape[1] > 1 else np.zeros(len(picks))
    df = pd.DataFrame({
        "chain": chain[picks], "draw": draw[picks], "selection_mean": chosen[picks], "validated_mean": mean,
        "validated_low": mean - 1.96 * se, "validated_high": mean + 1.96 * se,
        "validated_solved": np.asarray(model.solved(val), bool),
    })
    if grid:
        df["path"] = [" ".join(map(str, paths[i])) for i in picks]
        df["kind"] = [bh.path_risk(model.env, tuple(paths[i])) for i in picks]
    return df
