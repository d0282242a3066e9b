"""The reproduction study (``cameo-mcmc reproduce``): the paper's claims and the ablations,
over independent seeds, at one env-step budget per problem.

Each *variant* is a model preset, a kernel and its options. A variant runs ``seeds``
independent chains (each chain its own key, split from the study's seed; chains share
nothing, so they are independent replicates) until the problem's env-step budget is spent
(``sampler.sample_budget``: MCwM pays 2N episodes a step, exact PM N). Every chain is then
scored on fresh episodes: its final policy (``eval_episodes`` episodes: solved in mean at
the model's threshold, solved in its best episode, goal reached), its late retained
policies (the accepted points of the last half, thinned: the fraction that solve, their
greedy paths on the grids, their cosine similarity). Figures are means over chains with a
90 % interval (Wilson for fractions, Student t for means).

Claims of the paper checked (Sec. V): Cartpole solved at K = 200 and Acrobot at -80 by
K = 500 (MCwM, Algorithm 1); CAMEO solves the sparse grids where MCwM stays stuck;
CAMEO's retained theta are less correlated; the state visitation of retained policies is
diverse. The ablation changes one ingredient of the default preset at a time.
"""

from __future__ import annotations

import time
from typing import Any

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics.behaviour import cosine_similarity, final_policies, mean_offdiagonal, path_risk, retained
from cameo_mcmc.diagnostics.inference_data import env_steps
from cameo_mcmc.envs.grids import GridWorld, shortest_paths
from cameo_mcmc.files import jsonable
from cameo_mcmc.sampling.ladder_adaptation import sample_tempered

from .claims import claims, fmt, targets
from .statistics import mean_interval, wilson
from .variants import FULL, GROUPS, QUICK, Sizes, Variant, variants
from .writers import rewrite, write

__all__ = ["FULL", "GROUPS", "QUICK", "Sizes", "Variant", "claims", "goal_paths", "main_job", "mean_interval",
           "reproduce", "rewrite", "run_variant", "sample_variant", "score_chains", "targets", "variants", "wilson",
           "write"]


# The study's evaluation streams, named: the scoring keys of a row are ``fold_in(row key,
# EVALUATION_FOLD)`` (then split into the final and the late policies' keys), and the README's
# main job runs seed + MAIN_JOB_SEED_OFFSET + i (the chains' own keys stay the row's).
EVALUATION_FOLD = 12345
MAIN_JOB_SEED_OFFSET = 1000


def sample_variant(v: Variant, model, algo, sizes: Sizes, key, budget: int | None = None):
    """The variant's chains: at an env-step budget (``budget`` per chain, or the grid's), for
    the control tasks' K steps, or pt-* with the model's tempering defaults (its ladder adapted
    first). Returns ``(result, hyperparameters used)``."""
    used = dict(algo.hyperparameters)  # what the row ran with (pt-*: its adapted ladder too)
    if v.kernel.startswith("pt-"):
        opts = dict(model.defaults.get("tempering", {}))
        steps = sizes.tempering_steps or opts.pop("num_steps", model.defaults["num_steps"])
        opts.pop("num_steps", None)
        if sizes.tempering_rounds:
            opts["rounds"] = sizes.tempering_rounds
        result = sample_tempered(model, key, kernel=v.kernel[3:], num_chains=sizes.seeds, num_steps=steps,
                                 **{**opts, **v.hyper})
        used.update(result.metadata["hyperparameters"])
    elif budget is not None:
        result = cm.sample_budget(algo, key, num_chains=sizes.seeds, budget=sizes.seeds * budget, segment=100)
    elif v.model in sizes.grid_budget:
        result = cm.sample_budget(algo, key, num_chains=sizes.seeds, budget=sizes.seeds * sizes.grid_budget[v.model],
                                  max_steps=sizes.max_steps)
    else:
        result = cm.sample(algo, key, num_chains=sizes.seeds, num_steps=sizes.control_steps[v.model], progress=False)
    return result, used


def score_chains(model, positions: np.ndarray, accepted: np.ndarray, sizes: Sizes, eval_key) -> tuple[dict, list]:
    """Each chain on fresh episodes from ``eval_key``: its final policy and its late retained
    policies (the accepted points of the last half, thinned). Returns ``(per_chain, goal
    paths)``, the greedy paths of late policies that reach the goal in >= 90 % of episodes."""
    k_final, k_late = jax.random.split(eval_key)
    final = final_policies(model, positions[:, -1], k_final, sizes.eval_episodes)
    grid = isinstance(model.env, GridWorld)
    chains = positions.shape[0]
    per_chain = dict(
        final_mean_return=final["mean_return"].tolist(),
        solved=final["solved_in_mean"].tolist(),
        best_episode_solved=final["solved_best_episode"].tolist(),
        goal_rate=final["goal_rate"].tolist() if grid else [float("nan")] * chains,
        acceptance=accepted.mean(1).tolist(),
    )
    late_solved, late_n, paths, cos = [], [], [], []
    for c in range(chains):
        kept = retained(positions[c:c + 1], accepted[c:c + 1], burn_in=0.5, max_policies=sizes.late_policies)
        if len(kept) == 0:  # no acceptance in the late half: the chain sat on one point
            kept = positions[c:c + 1, -1]
        late = final_policies(model, kept, jax.random.fold_in(k_late, c), sizes.late_episodes)
        late_solved.append(float(late["solved_in_mean"].mean()))
        late_n.append(len(kept))
        cos.append(mean_offdiagonal(cosine_similarity(kept)))
        if grid:
            paths += [p for p, ok in zip(late.attrs["paths"], late["goal_rate"] >= 0.9)
                      if ok and p[-1] == model.env.goal]
    per_chain.update(late_solved=late_solved, late_policies=late_n, cosine=cos)
    return per_chain, paths


def goal_paths(env: GridWorld, paths: list) -> dict:
    """The distinct goal paths: how many of the shortest, their edge/safe split, their lengths."""
    moves, n_short = shortest_paths(env)
    distinct = sorted(set(paths))
    shortest = [p for p in distinct if len(p) - 1 == moves and p[-1] == env.goal]
    return dict(
        shortest_total=n_short, shortest_found=len(shortest), distinct_goal_paths=len(distinct),
        edge=sum(path_risk(env, p) == "edge" for p in distinct),
        safe=sum(path_risk(env, p) == "safe" for p in distinct),
        lengths=sorted({len(p) - 1 for p in distinct}),
    )


def run_variant(v: Variant, sizes: Sizes, seed: int, budget: int | None = None,
                eval_key=None) -> dict[str, Any]:
    """Sample the variant's chains (``sample_variant``) and score them (``score_chains``);
    per-chain figures and their summaries. ``budget``: env steps per chain instead of the
    grid's (rows with ``budget_of``); pt-* rows' env steps include the ladder adaptation.
    ``eval_key``: the scoring episodes' key (default ``fold_in(key(seed), EVALUATION_FOLD)``)."""
    t0 = time.perf_counter()
    model, algo = v.build()
    key = jax.random.key(seed)
    result, used = sample_variant(v, model, algo, sizes, key, budget)
    positions, accepted = np.asarray(result.positions), np.asarray(result.infos.is_accepted)
    eval_key = jax.random.fold_in(key, EVALUATION_FOLD) if eval_key is None else eval_key
    per_chain, paths = score_chains(model, positions, accepted, sizes, eval_key)
    solved = np.asarray(per_chain["solved"])
    out: dict[str, Any] = dict(
        id=v.id, label=v.label, model=v.model, kernel=v.kernel, preset=v.preset, prior=str(model.prior),
        group=v.group, env=dict(model.options), hyper=jsonable(used),
        chains=sizes.seeds,
        env_steps=int(env_steps(result.infos).sum()) + int((result.metadata or {}).get("adaptation_env_steps", 0)),
        mh_steps=int(positions.shape[1]), wall_s=time.perf_counter() - t0, per_chain=per_chain,
        solved=wilson(int(solved.sum()), sizes.seeds),
        best_episode_solved=wilson(int(np.sum(per_chain["best_episode_solved"])), sizes.seeds),
        final_mean_return=mean_interval(per_chain["final_mean_return"]),
        late_solved=mean_interval(per_chain["late_solved"]),
        goal_rate=mean_interval(per_chain["goal_rate"]),
        acceptance=float(accepted.mean()),
        cosine=mean_interval(per_chain["cosine"]),
    )
    if isinstance(model.env, GridWorld):
        out["paths"] = goal_paths(model.env, paths)
    return out


def main_job(sizes: Sizes, seed: int, chains: int = 4, seeds: list[int] | None = None) -> dict[str, Any]:
    """The README's main job, ``cameo-mcmc run cliff`` (the model's default kernel, 4 chains,
    its default K, final policies on 100 fresh episodes), repeated for ``main_job_runs``
    independent seeds (default ``seed + MAIN_JOB_SEED_OFFSET + i``): how many chains each run
    ends solved."""

    model = models.get("cliff")
    algo = model.algorithm()
    kernel = algo.kernel_name
    steps = sizes.main_job_steps or model.defaults["num_steps"]
    seeds = seeds or [seed + MAIN_JOB_SEED_OFFSET + i for i in range(sizes.main_job_runs)]
    solved, walls = [], []
    for run_seed in seeds:
        t0 = time.perf_counter()
        key = jax.random.key(run_seed)
        r = cm.sample(algo, key, num_chains=chains, num_steps=steps, progress=False)
        final = final_policies(model, np.asarray(r.final_state.position), jax.random.fold_in(key, 99), 100)
        solved.append(int(final["solved_in_mean"].sum()))
        walls.append(time.perf_counter() - t0)
    ok = sum(k >= 3 for k in solved)
    return dict(kernel=kernel, chains=chains, steps=steps, solved_per_run=solved,
                runs_meeting=wilson(ok, len(solved)), chain_solved=wilson(sum(solved), chains * len(solved)),
                wall_s=walls, seeds=seeds)


def reproduce(out: str, *, quick: bool = False, seed: int = 2026, models_: tuple[str, ...] | None = None,
              groups: tuple[str, ...] = GROUPS, command: str = "cameo-mcmc reproduce",
              progress: bool = True) -> dict:
    """Run the study and write its files; returns their paths. ``groups`` keeps the rows
    whose group starts with one of them ("paper", "default", "ablation")."""
    import sys

    sizes = QUICK if quick else FULL
    names = models_ or ("cartpole", "acrobot", "cliff", "gridworld")
    grids = tuple(n for n in names if n in ("cliff", "gridworld"))
    controls = tuple(n for n in names if n in ("cartpole", "acrobot"))
    t0 = time.perf_counter()
    rows = []
    todo = [v for v in variants(grids, controls) if v.group.startswith(tuple(groups))]
    for i, v in enumerate(todo):
        budget = None
        if v.budget_of is not None:
            ref = [r for r in rows if r["model"] == v.model and r["id"] == v.budget_of]
            budget = ref[0]["env_steps"] // ref[0]["chains"] if ref else None
        rows.append(run_variant(v, sizes, seed, budget))
        if progress:
            r = rows[-1]
            print(f"[{i + 1}/{len(todo)}] {v.model:9} {v.label:55} solved {fmt(r['solved'], True):18} "
                  f"return {fmt(r['final_mean_return']):24} {r['wall_s']:.0f} s", file=sys.stderr, flush=True)
    job = None
    if "cliff" in grids and "default" in groups:
        job = main_job(sizes, seed)
        if progress:
            print(f"main job: solved chains per run {job['solved_per_run']}", file=sys.stderr, flush=True)
    return write(rows, out, command=command, sizes=sizes, seed=seed, wall_s=time.perf_counter() - t0, job=job)
