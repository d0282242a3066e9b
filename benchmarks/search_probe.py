"""Kernels side by side at one env-step budget per chain: the search probe.

    python benchmarks/search_probe.py cartpole --seeds 11 12 --chains 16 \
        --settings mcwm:20:1 pm:5:5 de:20:1 de:5:5

A setting is KERNEL:N:T[:NAME=VALUE...] (kernel, episodes per estimate, temperature, and any
other hyperparameter of the kernel, e.g. de:5:5:jitter=0.05 or pm:5:5:utility=exp-mean; with
warmup=STEPS, target_acceptance=A or covariance=1 the random walk's scale is adapted first,
``sampling.warmup.sample_adapted``, in at most half the budget). Every run gets the
env steps of the paper's budget (K MH steps of MCwM with N = 20: ``--budget`` overrides it),
spent through ``sample_budget``; each chain's final policy is scored on 100 fresh episodes.
Prints, per setting and seed: MH steps, acceptance, mean final return, chains solved in mean,
the median env steps to a chain's first solve (its position every 25 MH steps, warmup's
included, scored on 100 fresh episodes not counted in the budget, as ``peers.py`` scores the
ES's mean); then per setting the solved fraction over all seeds with a 90 % Wilson interval.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics.behaviour import final_policies
from cameo_mcmc.episodes.rollout import batched_rollout
from cameo_mcmc.sampling.warmup import sample_adapted
from cameo_mcmc.study.statistics import wilson


def first_solves(model, checks, key) -> np.ndarray:
    """Each chain's env steps to its first solve: ``checks`` is a list of (positions [chain, D],
    env steps so far [chain]) in order; each position is scored on 100 fresh episodes (not
    counted in the budget); NaN for a chain never solved at a check."""
    score = batched_rollout(model.env, model.policy, 100)
    first = np.full(len(checks[0][1]), np.nan)
    for j, (positions, spent) in enumerate(checks):
        todo = np.isnan(first)
        if not todo.any():
            break
        traj = score(jnp.asarray(positions), jax.random.split(jax.random.fold_in(key, j), len(first)))
        solved = np.asarray(model.solved(traj.returns(1.0)))
        first = np.where(todo & solved, spent, first)
    return first


def _checks(res, every: int = 25, warmup=None):
    """(positions, env steps so far) every ``every`` MH steps of a run, warmup's segments first."""
    env = np.cumsum(np.asarray(res.infos.env_steps, np.int64), axis=1)  # [chain, draw]
    out, offset = [], 0
    if warmup is not None:
        out = list(zip(warmup.segment_positions, warmup.segment_env_steps))
        offset = warmup.segment_env_steps[-1]
    pos = np.asarray(res.positions)
    for d in range(every - 1, pos.shape[1], every):
        out.append((pos[:, d], offset + env[:, d]))
    return out


def run(model, kernel: str, n: int, t: float, chains: int, budget: int, seed: int, **extra):
    t0 = time.perf_counter()
    warm = {k: extra.pop(k) for k in ("warmup", "target_acceptance", "covariance") if k in extra}
    warmup = None
    if warm:  # warmup adaptation (at most half the budget), then the frozen kernel
        res, warmup = sample_adapted(model, jax.random.key(seed), kernel=kernel, num_chains=chains,
                                     warmup_steps=int(warm.pop("warmup", 500)), budget=budget * chains,
                                     warmup_budget=budget * chains // 2, num_episodes=n, temperature=t,
                                     covariance=bool(warm.pop("covariance", 0)), return_warmup=True,
                                     **warm, **extra)
    else:
        algo = model.algorithm(kernel, num_episodes=n, temperature=t, **extra)
        res = cm.sample_budget(algo, jax.random.key(seed), num_chains=chains, budget=budget * chains, segment=25)
    wall = time.perf_counter() - t0
    finals = final_policies(model, np.asarray(res.positions[:, -1]), jax.random.key(10_000 + seed), 100)
    acc = float(np.mean(np.asarray(res.infos.is_accepted)))
    first = first_solves(model, _checks(res, warmup=warmup), jax.random.key(20_000 + seed))
    if "warmup" in res.metadata:
        w = res.metadata["warmup"]
        print(f"    warmup: {w['num_steps']} steps, {w['env_steps'] / chains:,.0f} env steps a chain, "
              f"frozen sigma {w['sigma']:.3g}, chains' scales {np.exp(np.min(w['log_scale'])):.2g}-"
              f"{np.exp(np.max(w['log_scale'])):.2g} x sigma, acceptance {np.mean(w['acceptance']):.2f}")
    return dict(steps=res.metadata["num_steps"], env=res.metadata["env_steps"] / chains, acc=acc,
                ret=float(finals["mean_return"].mean()), solved=int(finals["solved_in_mean"].sum()), wall=wall,
                first=first, goal_paths=solved_paths(finals))


def solved_paths(finals) -> list:
    """The greedy paths of the final policies that solve in mean (grids; [] elsewhere)."""
    paths = finals.attrs.get("paths")
    if paths is None:
        return []
    return [tuple(int(c) for c in p) for p, ok in zip(paths, finals["solved_in_mean"]) if ok]


def _value(text: str):
    if text in ("True", "False"):
        return text == "True"  # e.g. common_resets=True
    try:
        return float(text)
    except ValueError:
        return text  # e.g. utility=exp-mean


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", choices=models.NAMES)
    ap.add_argument("--seeds", type=int, nargs="+", default=[11, 12])
    ap.add_argument("--chains", type=int, default=16)
    ap.add_argument("--budget", type=int, default=None, help="env steps per chain (default: the paper's K "
                    "MCwM steps at N = 20, measured by a short MCwM run's steps per MH step)")
    ap.add_argument("--settings", nargs="+", default=["mcwm:20:1", "pm:5:5", "de:20:1", "de:5:5"])
    args = ap.parse_args(argv)
    model = models.get(args.model)
    budget = args.budget or {"cartpole": 1_400_000, "acrobot": 3_000_000}.get(args.model, 1_000_000)
    print(f"{args.model}: {args.chains} chains, {budget:,} env steps per chain, seeds {args.seeds}")
    print(f"{'setting':>22} {'seed':>5} {'MH steps':>8} {'accept':>7} {'final return':>12} {'solved':>7} "
          f"{'first solve (median)':>20} {'s':>6}")
    totals, firsts = {}, {}
    for setting in args.settings:
        kernel, n, t, *more = setting.split(":")
        extra = {k: _value(v) for k, v in (m.split("=") for m in more)}
        for seed in args.seeds:
            r = run(model, kernel, int(n), float(t), args.chains, budget, seed, **extra)
            totals.setdefault(setting, []).append(r["solved"])
            firsts.setdefault(setting, []).append(r["first"])
            med = np.nanmedian(r["first"]) / 1e6 if np.isfinite(r["first"]).any() else np.nan
            print(f"{setting:>22} {seed:>5} {r['steps']:>8} {r['acc']:>7.3f} {r['ret']:>12.1f} "
                  f"{r['solved']:>4}/{args.chains} {med:>19.2f}M {r['wall']:>6.0f}", flush=True)
    print("\nsolved fraction over seeds (90 % Wilson interval):")
    for setting, solved in totals.items():
        k, n = sum(solved), args.chains * len(solved)
        _, lo, hi = wilson(k, n)
        f = np.concatenate(firsts[setting])
        hit = np.isfinite(f)
        med = f"median {np.median(f[hit]) / 1e6:.2f}M env steps to the first solve ({hit.sum()} of {n} " \
              f"chains solved at a check)" if hit.any() else "no chain solved at a check"
        print(f"  {setting:>22}: {k}/{n} = {k / n:.0%} [{lo:.0%}, {hi:.0%}]; {med}")


if __name__ == "__main__":
    main()
