"""Sparse rewards nobody here wrote: gymnax's MountainCar-v0 and bsuite's DeepSea, CAMEO (a
visit-count novelty shared by the chains, annealed off) against exact PM and MCwM at one
env-step budget, over independent seeds (the ``gymnax`` extra; ``--peers`` adds evosax's
CMA-ES, OpenES and SimpleGA at one chain's budget: the ``peers`` extra).

    python examples/sparse_gymnax.py mountaincar --seeds 31 32 33 34 35 36 37 38 [--peers]
    python examples/sparse_gymnax.py deepsea --seeds 31 32 33 34 35 36 37 38 [--peers OpenES SimpleGA]

MountainCar-v0: -1 a step until the flag, 200 steps: a random policy almost never sees the
flag, so every episode returns -200 (the cliff's plateau again); the policy is the paper's
1 x 8 ReLU MLP on the observation rescaled to [-1, 1] by its box (a ``NetworkPolicy``: the
raw velocity is a hundredth of the position's scale), counts over a 16 x 16 grid of that box.
DeepSea (Osband et al. 2020): an N x N grid, the treasure (+1) behind N right-moves in a row,
each right-move costing 0.01 / N: a random policy finds it with probability 2^-N; the
paper's MLP on the one-hot cell, counts over SimHash keys of it.

For each method and seed, over its chains: the fraction that *reached the goal* (some
episode of a current or proposed point reached the flag / the treasure), the env steps to a
chain's first goal, and the fraction whose *final* policy solves the task on 100 fresh
episodes (MountainCar: mean return >= -110, gymnasium's threshold; DeepSea: mean return >=
0.5, the treasure in most episodes). CAMEO runs K steps; exact PM and MCwM run until they
have spent CAMEO's env steps. Intervals: 90 % Wilson over the chains of all seeds.

Settings (chosen on tuning seed 11, reported on 31-38: docs/sparse-gymnax.md): MountainCar
exp-mean utility, T = 2, N = 20, a N(0, 3^2) prior, K = 3000; DeepSea N = 20 (size), exp-mean,
T = 0.1 (its returns lie in [0, 1]), N = 10, the N(0, 1) prior, K = 8000; CAMEO's weight 1 for
the first quarter of K, then 0; sigma = ``models.generic_sigma``.
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics.behaviour import final_policies
from cameo_mcmc.study.statistics import mean_interval, wilson

METHODS = ("cameo", "pm", "mcwm")


def box_mlp(env, hidden: int = 8) -> cm.NetworkPolicy:
    """The paper's 1 x ``hidden`` ReLU MLP on the observation rescaled to [-1, 1] by its box."""
    low, high = np.asarray(env.obs_low, np.float32), np.asarray(env.obs_high, np.float32)
    mid, half = (low + high) / 2, (high - low) / 2

    def apply(p, obs):
        return jax.nn.relu(((obs - mid) / half) @ p["W1"] + p["b1"]) @ p["W2"] + p["b2"]

    d, a = env.obs_size, env.num_actions
    example = {"W1": np.zeros((d, hidden), np.float32), "b1": np.zeros(hidden, np.float32),
               "W2": np.zeros((hidden, a), np.float32), "b2": np.zeros(a, np.float32)}
    sigma = models.generic_sigma(d * hidden + hidden + hidden * a + a)
    return cm.NetworkPolicy(apply, example, d, a, init_scale=sigma, name="box-mlp")


def problem(name: str, size: int, steps: int | None, **over):
    """``(model, plateau, cameo_options)``: a point reached the goal when one of its episodes
    returned more than ``plateau``. ``over``: the kernels' defaults to replace (``temperature``,
    ``utility``, ``curiosity_weight``)."""
    weight = over.pop("curiosity_weight", None) or 1.0
    over = {k: v for k, v in over.items() if v is not None}
    if name == "mountaincar":
        env = cm.envs.make("gymnax:MountainCar-v0")
        d = {**dict(temperature=2.0, utility="exp-mean", num_episodes=20, num_steps=steps or 3000,
                    prior="normal:3"), **over}
        model = models.custom(env, name="gymnax:MountainCar-v0", solved_threshold=-110.0, policy=box_mlp(env), **d)
        return model, -200.0, dict(curiosity_options=dict(bins=16), curiosity_weight=weight)
    # DeepSea: every episode ends after `size` steps; the horizon is one more, so none is truncated
    env = cm.envs.make("gymnax:DeepSea-bsuite", size=size, max_steps_in_episode=size + 1)
    d = {**dict(temperature=0.1, utility="exp-mean", num_episodes=10, num_steps=steps or 8000), **over}
    model = models.custom(env, name=f"DeepSea-bsuite-{size}", solved_threshold=0.5, **d)
    return model, 0.0, dict(curiosity_options=dict(bits=12), curiosity_weight=weight)


def algorithm(model, method: str, cameo_options: dict, explore: float):
    if method == "cameo":
        k = model.defaults["num_steps"]
        return cm.cameo(model, curiosity="counts", explore_steps=int(round(explore * k)), **cameo_options)
    if method == "pm":
        return model.algorithm("pm")
    return cm.mcwm(model)  # the paper's Algorithm 1: the current point re-estimated every step


def chain_stats(result, plateau: float) -> tuple[np.ndarray, np.ndarray]:
    """Per chain: whether a current or proposed point's episodes reached the goal, and the env
    steps the chain had spent at its first such step (nan where never)."""
    hit = (np.asarray(result.infos.current_aux.mean_return) > plateau) | (
        np.asarray(result.infos.proposal_aux.mean_return) > plateau)
    spent = np.cumsum(np.asarray(result.infos.env_steps, np.float64), axis=1)
    reached = hit.any(axis=1)
    first = np.where(reached, spent[np.arange(len(hit)), hit.argmax(axis=1)], np.nan)
    return reached, first


def run_seed(model, plateau, cameo_options, seed: int, chains: int, explore: float) -> dict:
    rows, budget = {}, None
    for method in METHODS:
        algo = algorithm(model, method, cameo_options, explore)
        key = jax.random.key(seed)
        if method == "cameo":
            result = cm.sample(algo, key, num_chains=chains, num_steps=model.defaults["num_steps"], progress=False)
            budget = int(np.asarray(result.infos.env_steps).sum())
        else:
            result = cm.sample_budget(algo, key, num_chains=chains, budget=budget)
        reached, first = chain_stats(result, plateau)
        final = final_policies(model, np.asarray(result.final_state.position), jax.random.key(10**6 + seed), 100)
        rows[method] = dict(reached=reached, first=first, solved=final["solved_in_mean"].to_numpy(bool),
                            final=final["mean_return"].to_numpy(), env=int(np.asarray(result.infos.env_steps).sum()))
    return rows


PEERS = ("CMA-ES", "OpenES", "SimpleGA")


def peers(model, seed: int, budget: int, names) -> dict:
    """evosax's ES (``benchmarks/peers.py``) at one chain's budget, from the policy's init scale."""
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "benchmarks"))
    from peers import run

    return {name: run(model, name, seed, budget, model.defaults["num_episodes"], 5, model.policy.init_scale)
            for name in names}


def _interval(k: int, n: int) -> str:
    p, lo, hi = wilson(k, n)
    return f"{k}/{n} = {p:.0%} [{lo:.0%}, {hi:.0%}]"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("problem", choices=("mountaincar", "deepsea"))
    ap.add_argument("--size", type=int, default=20, help="DeepSea's N (default 20)")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(31, 39)))
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--steps", type=int, default=None, help="CAMEO's K (default 3000 MountainCar, 8000 DeepSea)")
    ap.add_argument("--explore", type=float, default=0.25, help="CAMEO's exploration phase, a fraction of K")
    ap.add_argument("--peers", nargs="*", choices=PEERS, default=None,
                    help="evosax's ES at one chain's budget (no names: all three; CMA-ES's D x D covariance makes "
                         "it slow on DeepSea's thousands of parameters)")
    ap.add_argument("--temperature", type=float, default=None, help="T (default 2 MountainCar, 0.1 DeepSea)")
    ap.add_argument("--utility", choices=("mean-exp", "exp-mean"), default=None, help="default: exp-mean")
    ap.add_argument("--prior", default=None, help="default: normal:3 MountainCar, normal:1 DeepSea")
    ap.add_argument("--num-episodes", type=int, default=None, help="N (default 20 MountainCar, 10 DeepSea)")
    ap.add_argument("--weight", type=float, default=None, help="CAMEO's curiosity weight w (default 1)")
    args = ap.parse_args(argv)
    model, plateau, cameo_options = problem(args.problem, args.size, args.steps, temperature=args.temperature,
                                            utility=args.utility, curiosity_weight=args.weight,
                                            prior=args.prior, num_episodes=args.num_episodes)
    print(f"{model.name}: {args.chains} chains, CAMEO K = {model.defaults['num_steps']} (exploration "
          f"{args.explore:.0%}, {cameo_options}), N = {model.defaults['num_episodes']}, "
          f"T = {model.defaults['temperature']:g}, utility {model.defaults.get('utility', 'mean-exp')}, "
          f"sigma = {model.defaults['sigma']:.3g}, seeds {args.seeds}")
    print(f"{'method':>8} {'seed':>5} {'env steps':>11} {'reached goal':>12} {'first goal (median)':>20} "
          f"{'solved':>6} {'final return':>12}")
    allrows: dict[str, list] = {}
    for seed in args.seeds:
        rows = run_seed(model, plateau, cameo_options, seed, args.chains, args.explore)
        if args.peers is not None:
            for name, r in peers(model, seed, rows["cameo"]["env"] // args.chains, args.peers or PEERS).items():
                rows[name] = dict(reached=np.array([np.nan]), first=np.array([r["first"] or np.nan], float),
                                  solved=np.array([r["solved"]]), final=np.array([r["ret"]]), env=r["env"])
        for method, r in rows.items():
            allrows.setdefault(method, []).append(r)
            reached = "-" if np.isnan(r["reached"]).all() else f"{int(np.sum(r['reached']))}/{len(r['reached'])}"
            first = f"{np.nanmedian(r['first']):,.0f}" if np.isfinite(r["first"]).any() else "never"
            print(f"{method:>8} {seed:>5} {r['env']:>11,} {reached:>12} {first:>20} "
                  f"{int(r['solved'].sum())}/{len(r['solved']):<4} {np.mean(r['final']):>12.2f}", flush=True)
    print("\nover all seeds: chains that reached the goal; chains whose final policy solves it (90 % Wilson); "
          "median env steps (of a chain, or of an ES run) to the first goal (peers: to the first solve of their "
          "mean, checked every 5 generations); the final policies' mean return, the mean over seeds of each "
          "seed's mean (90 % Student t over seeds)")
    for method, rs in allrows.items():
        reached = np.concatenate([r["reached"] for r in rs])
        solved = np.concatenate([r["solved"] for r in rs])
        first = np.concatenate([r["first"] for r in rs])
        got = "-" if np.isnan(reached.astype(float)).all() else _interval(int(np.sum(reached)), len(reached))
        med = f"{np.nanmedian(first) / 1e6:.3f}M" if np.isfinite(first).any() else "never"
        ret = mean_interval([np.mean(r["final"]) for r in rs])  # over seeds: a seed's chains are one run
        print(f"  {method:>8}: reached {got}; solved {_interval(int(solved.sum()), len(solved))}; first {med}; "
              f"final return {ret[0]:.2f} [{ret[1]:.2f}, {ret[2]:.2f}]")
    return allrows


if __name__ == "__main__":
    main()
