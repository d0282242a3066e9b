"""Continuous control: the model's default kernel against exact PM and MCwM at its env-step
budget, and evosax's ES at one chain's budget, over independent seeds.

    python benchmarks/continuous_study.py mountaincar-continuous --seeds 31 32 33 34 35 36 37 38 [--peers]
    python benchmarks/continuous_study.py pendulum --seeds 31 32 33 34 35 36 37 38 [--peers]

For each method and seed: the chains that reached the goal (MountainCarContinuous: some episode
of a current or proposed point ended at the flag, read from its mean length < the horizon), the
env steps a chain had spent at its first goal, and each chain's final policy on 100 fresh
episodes, as the stochastic policy that is sampled and as its mean action (what a user replays,
what the ES optimise): mean return, solved (the model's threshold: 90 MountainCarContinuous,
-200 Pendulum), and the distinct behaviours of the final mean-action policies
(``diagnostics.behaviour.continuous_behaviour``). The default kernel runs K steps; exact PM and
MCwM run until they have spent its env steps; each ES (``benchmarks/peers.py``: candidates play
their mean action) runs at one chain's share; an ES run reached the goal when an episode of one
of its candidates did. ``--set name=value`` replaces a default of the
model (how the defaults were chosen, on other seeds: docs/continuous.md).
"""

from __future__ import annotations

import argparse
import ast
import os
import sys
import time

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc.kernels import specs
from cameo_mcmc import models
from cameo_mcmc.diagnostics.behaviour import continuous_behaviour, final_policies
from cameo_mcmc.study.statistics import mean_interval, wilson


def reached_goal(model, result) -> tuple[np.ndarray, np.ndarray]:
    """Per chain: whether a point's episodes reached the goal, and the env steps at the first."""
    H = model.env.max_steps
    if not getattr(model.env, "goal_on_termination", False):
        n = np.asarray(result.infos.env_steps).shape[0]
        return np.full(n, np.nan), np.full(n, np.nan)
    hit = (np.asarray(result.infos.current_aux.mean_length) < H) | (np.asarray(result.infos.proposal_aux.mean_length) < H)
    spent = np.cumsum(np.asarray(result.infos.env_steps, np.float64), axis=1)
    reached = hit.any(axis=1)
    first = np.where(reached, spent[np.arange(len(hit)), hit.argmax(axis=1)], np.nan)
    return reached.astype(float), first


def score(model, thetas, seed) -> dict:
    final = final_policies(model, np.asarray(thetas), jax.random.key(10**6 + seed), 100)
    behaviours = continuous_behaviour(model, np.asarray(thetas))
    return dict(final=final["mean_return"].to_numpy(), mean_final=final["mean_action_return"].to_numpy(),
                solved=final["mean_action_solved"].to_numpy(bool), behaviours=behaviours)


def run_seed(model, seed: int, chains: int, methods) -> dict:
    rows, budget = {}, None
    for method in methods:
        t0 = time.perf_counter()
        key = jax.random.key(seed)
        if budget is None:
            result = cm.sample(model.algorithm(method), key, num_chains=chains,
                               num_steps=model.defaults["num_steps"], progress=False)
            budget = int(np.asarray(result.infos.env_steps).sum())
        else:
            algo = cm.mcwm(model) if method == "mcwm" else model.algorithm(method)
            result = cm.sample_budget(algo, key, num_chains=chains, budget=budget)
        reached, first = reached_goal(model, result)
        rows[method] = dict(reached=reached, first=first, env=int(np.asarray(result.infos.env_steps).sum()),
                            wall=time.perf_counter() - t0, **score(model, result.final_state.position, seed))
    return rows


def peers(model, seed: int, budget: int, names) -> dict:
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from peers import run

    out = {}
    for name in names:
        r = run(model, name, seed, budget, model.defaults["num_episodes"], 5, model.policy.mean_network.init_scale)
        s = score(model, r["theta"][None], seed)
        goal = getattr(model.env, "goal_on_termination", False)
        out[name] = dict(reached=np.array([float(r["first_goal"] is not None) if goal else np.nan]),
                         first=np.array([r["first_goal"] or np.nan], float), env=r["env"], wall=r["wall"], **s)
    return out


def _interval(k: int, n: int) -> str:
    p, lo, hi = wilson(k, n)
    return f"{k}/{n} = {p:.0%} [{lo:.0%}, {hi:.0%}]"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", choices=models.CONTINUOUS)
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(31, 39)))
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--methods", nargs="+", default=None, help="default: the model's kernel, pm, mcwm")
    ap.add_argument("--peers", nargs="*", default=None, help="evosax's ES (no names: OpenES CMA-ES ARS)")
    ap.add_argument("--set", nargs="*", default=[], help="name=value: a model default to replace")
    ap.add_argument("--std", type=float, default=None, help="the Gaussian policy's std (relative to the half-width)")
    args = ap.parse_args(argv)
    model = models.get(args.model, **({} if args.std is None else dict(std=args.std)))
    for item in args.set:
        k, v = item.split("=", 1)
        try:
            v = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            pass
        if "." in k:  # novelty.curiosity_weight=3
            outer, inner = k.split(".", 1)
            model.defaults[outer] = {**model.defaults[outer], inner: v}
        else:
            model.defaults[k] = v
    chains_kernel = model.defaults["kernel"] if specs.get(model.defaults["kernel"]).driver == "sample" else "pm"
    methods = args.methods or list(dict.fromkeys([chains_kernel, "pm", "mcwm"]))  # SMC: smc_study.py
    print(f"{model.name}: {args.chains} chains, K = {model.defaults['num_steps']}, defaults {model.defaults}, "
          f"policy {model.policy.describe()}, prior {model.prior}, seeds {args.seeds}")
    print(f"{'method':>8} {'seed':>5} {'env steps':>11} {'reached':>8} {'first goal':>11} {'solved':>6} "
          f"{'stoch. ret':>10} {'mean-act ret':>12} {'behaviours':>24} {'s':>5}")
    allrows: dict[str, list] = {}
    for seed in args.seeds:
        rows = run_seed(model, seed, args.chains, methods)
        if args.peers is not None:
            budget = rows[methods[0]]["env"] // args.chains
            rows.update(peers(model, seed, budget, args.peers or ["OpenES", "CMA-ES", "ARS"]))
        for method, r in rows.items():
            allrows.setdefault(method, []).append(r)
            reached = "-" if np.isnan(r["reached"]).all() else f"{int(np.nansum(r['reached']))}/{len(r['reached'])}"
            first = f"{np.nanmin(r['first']):,.0f}" if np.isfinite(r["first"]).any() else "never"
            print(f"{method:>8} {seed:>5} {r['env']:>11,} {reached:>8} {first:>11} "
                  f"{int(r['solved'].sum())}/{len(r['solved']):<4} {np.mean(r['final']):>10.1f} "
                  f"{np.mean(r['mean_final']):>12.1f} {' '.join(r['behaviours']):>24} {r['wall']:>5.0f}", flush=True)
    print("\nover all seeds: runs in which some chain (ES: some candidate) reached the goal; chains (ES: runs) whose "
          "final mean-action policy solves it (90 % Wilson); median over the runs that reached it of the env steps to "
          "a run's first goal (a chain's own env steps; an ES run's); final returns (stochastic, mean action): the mean "
          "over seeds of each seed's mean (90 % Student t over seeds); distinct behaviours of the final policies")
    for method, rs in allrows.items():
        solved = np.concatenate([r["solved"] for r in rs])
        runs = "-" if np.isnan(rs[0]["reached"]).all() else f"{sum(bool(np.nansum(r['reached'])) for r in rs)}/{len(rs)}"
        firsts = [np.nanmin(r["first"]) for r in rs if np.isfinite(r["first"]).any()]
        med = f"{np.median(firsts) / 1e6:.3f}M" if firsts else "never"
        sto = mean_interval([np.mean(r["final"]) for r in rs])
        mean = mean_interval([np.mean(r["mean_final"]) for r in rs])
        kinds = sorted({b for r in rs for b in r["behaviours"]})
        print(f"  {method:>8}: runs reaching the goal {runs}; solved {_interval(int(solved.sum()), len(solved))}; "
              f"first {med}; stochastic {sto[0]:.1f} [{sto[1]:.1f}, {sto[2]:.1f}]; mean action {mean[0]:.1f} "
              f"[{mean[1]:.1f}, {mean[2]:.1f}]; behaviours {len(kinds)}: {' '.join(kinds)}")
    return allrows


if __name__ == "__main__":
    main()
