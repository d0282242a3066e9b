"""Distinct optimal policies: what a method found along its run and what its final sample holds.

    python benchmarks/diversity.py cliff --seeds 31 32 33 34 35 36 37 38            # our default and exact PM
    python benchmarks/peers.py cliff --peers MAP-Elites CMA-ES --seeds 31 ... 38 --budget B   # the peers' rows

A policy's behaviour (``behaviour``): on the grids its greedy path from the start (when it ends on
the goal), on DeepSea the columns of its greedy episode (when it takes the treasure: one path
does), on the continuous tasks the label of its mean action's episode from the task's standard
start (``diagnostics.behaviour.continuous_behaviour``: the first move's direction and the number
of swings before the flag; "stuck" is none). ``Discoveries`` walks a run's candidates in the order
the run evaluated them: a candidate whose own episodes solve the task in mean (the model's
``solved`` on the returns it was scored with) and whose behaviour is new is a discovery, at the
env steps the run had spent. Printed per run: the distinct optimal behaviours found, the env steps
to the first and to the k-th, and of the final sample (our chains' retained draws, thinned to 400;
MAP-Elites' archive; an ES's final mean) the share that solves on 100 fresh episodes and the
distinct behaviours among those. Our rows run the model's default kernel as ``cameo-mcmc run``
does (its chains and steps; tempered SMC: 4 populations, the final particles as the sample and as
the only candidates counted, at the run's env steps) and exact PM at the same env-step budget
(``sample_budget``).
"""

from __future__ import annotations

import argparse
from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.envs.grids import GridWorld
from cameo_mcmc.episodes.rollout import batched_rollout

K_TH = 2  # the second distinct optimal behaviour: the first that a single optimum does not give
TASKS = (*models.ALL_NAMES, "deepsea")  # deepsea: bsuite's DeepSea-20 as examples/sparse_gymnax.py builds it


def task(name: str):
    """The model of a task name (``TASKS``)."""
    if name != "deepsea":
        return models.get(name)
    import pathlib
    import sys

    sys.path.insert(0, str(pathlib.Path(__file__).parents[1] / "examples"))
    from sparse_gymnax import problem

    return problem("deepsea", 20, None)[0]


def is_deep_sea(env) -> bool:
    return type(getattr(env, "env", None)).__name__ == "DeepSea"


def behaviour(model, thetas: np.ndarray) -> list[str | None]:
    """Each policy's behaviour (module docstring); None where it has none (no goal, stuck)."""
    from cameo_mcmc.diagnostics import behaviour as bh

    thetas = np.asarray(thetas, np.float32)
    if len(thetas) == 0:
        return []
    if isinstance(model.env, GridWorld):
        paths = bh.greedy_paths(model.env, model.policy, thetas)
        return [" ".join(map(str, p)) if p[-1] == model.env.goal else None for p in paths]
    if is_deep_sea(model.env):
        columns, returns = (np.asarray(x) for x in _deep_sea_greedy(model.env, model.policy)(jnp.asarray(thetas)))
        solved = np.asarray(model.solved(returns[:, None]), bool)
        return [" ".join(map(str, c)) if ok else None for c, ok in zip(columns, solved)]
    labels = bh.continuous_behaviour(model, thetas)
    if not labels:
        raise ValueError(f"{model.name}: no behaviour label (grids and the continuous tasks have one)")
    return [None if s == "stuck" else s for s in labels]


@lru_cache(maxsize=4)
def _deep_sea_greedy(env, policy):
    """Each theta's greedy episode from the start: its columns row by row ``[B, size]`` and its
    return ``[B]`` (DeepSea's start and moves are deterministic)."""
    size = env.env.size

    def one(theta):
        def body(carry, _):
            obs, state, total = carry
            _, state, reward, _, _ = env.step(jax.random.key(0), state, policy.greedy(theta, obs))
            return (env.observe(state), state, total + reward), state.column

        obs, state = env.reset(jax.random.key(0))
        (_, _, total), columns = jax.lax.scan(body, (obs, state, jnp.float32(0.0)), None, length=size)
        return columns, total

    return jax.jit(jax.vmap(one))


class Discoveries:
    """The env steps at which each optimal behaviour was first evaluated (module docstring)."""

    def __init__(self, model):
        self.model = model
        self.first: dict[str, int] = {}

    def add(self, thetas: np.ndarray, returns: np.ndarray, spent) -> None:
        """``thetas [B, D]`` scored with ``returns [B, E]`` by env step ``spent`` (one for all, or
        ``[B]``: a whole run's candidates at once, their behaviours in one batch)."""
        solved = np.asarray(self.model.solved(np.asarray(returns)), bool)
        spent = np.broadcast_to(np.asarray(spent, np.int64), solved.shape)[solved]
        order = np.argsort(spent, kind="stable")
        for key, s in zip(behaviour(self.model, np.asarray(thetas)[solved][order]), spent[order]):
            if key is not None and key not in self.first:
                self.first[key] = int(s)

    def summary(self) -> dict:
        steps = sorted(self.first.values())
        return dict(found=len(steps), first_found=steps[0] if steps else None,
                    kth_found=steps[K_TH - 1] if len(steps) >= K_TH else None)


def final_sample(model, thetas: np.ndarray, key, mean_action: bool = False) -> dict:
    """The share of ``thetas`` solving in mean on 100 fresh episodes (their mean action where
    ``mean_action``: what an ES and MAP-Elites optimise on a continuous task) and the distinct
    behaviours of those that do."""
    thetas = np.asarray(thetas, np.float32)
    play = model.policy.mean_action() if mean_action and model.env.continuous else model.policy
    ret = np.asarray(batched_rollout(model.env, play, 100)(jnp.asarray(thetas),
                                                           jax.random.split(key, len(thetas))).returns(1.0))
    solved = np.asarray(model.solved(ret), bool)
    keys = {k for k in behaviour(model, thetas[solved]) if k is not None}
    return dict(size=len(thetas), share=float(solved.mean()) if len(thetas) else float("nan"), distinct=len(keys))


def default_algorithm(model, kernel: str | None, hyper: dict):
    """What a user runs on the task: ``kernel`` with ``hyper`` where given, else the model's
    default; DeepSea's: examples/sparse_gymnax.py's CAMEO (counts, a quarter of K exploring)."""
    if kernel is None and is_deep_sea(model.env):
        from sparse_gymnax import algorithm

        return algorithm(model, "cameo", dict(curiosity_options=dict(bits=12), curiosity_weight=1.0), 0.25)
    return model.algorithm(kernel, **hyper)


def ours(model, algo, seed: int, budget: int | None, chains: int = 4) -> tuple[dict, int]:
    """One run of ``algo`` (at the model's steps) or, with ``budget``, at that env-step budget;
    its discoveries along the draws and its final sample."""
    from cameo_mcmc.diagnostics import to_inference_data
    from cameo_mcmc.diagnostics.behaviour import retained_index

    key = jax.random.key(seed)
    if algo.kernel_name == "smc":  # populations: the final particles are the sample (discoveries along
        r = cm.sample_smc(algo, key, num_populations=chains, progress=False)  # the levels are not tracked)
        thetas = np.asarray(r.positions).reshape(-1, model.policy.num_params)
        found = Discoveries(model)
        found.add(thetas, np.asarray(r.mean_return).reshape(-1, 1), int(np.sum(r.env_steps)))
        final = final_sample(model, thetas, jax.random.fold_in(key, 10**7))
        return {**found.summary(), **{f"final_{k}": v for k, v in final.items()}}, int(np.sum(r.env_steps))
    if budget is None:
        r = cm.sample(algo, key, num_chains=chains, num_steps=int(model.defaults.get("num_steps", 4000)),
                      progress=False)
    else:
        r = cm.sample_budget(algo, key, num_chains=chains, budget=budget)
    idata = to_inference_data(r, model, seed=seed)
    post = idata.posterior
    theta = np.asarray(post["theta"].values)  # [C, K, D] (the retained draws; exploration in warmup)
    steps = np.asarray(idata.sample_stats["env_steps"].values).sum(0).cumsum()
    spent0 = int(idata.posterior.attrs.get("adaptation_env_steps", 0))
    found = Discoveries(model)
    if hasattr(idata, "warmup_posterior"):  # the exploration phase's draws are evaluated too
        ws = np.asarray(idata.warmup_sample_stats["env_steps"].values).sum(0).cumsum()
        found.add(*_every_tenth(idata.warmup_posterior, ws))
    found.add(*_every_tenth(post, spent0 + steps))
    chain, draw = retained_index(idata.sample_stats["is_accepted"].values, 0.5, 400)
    final = final_sample(model, theta[chain, draw], jax.random.fold_in(key, 10**7))
    return {**found.summary(), **{f"final_{k}": v for k, v in final.items()}}, int(spent0 + steps[-1])


def _every_tenth(posterior, spent: np.ndarray):
    """Every chain's draw at every 10th step, step-major: (thetas, returns [n, 1], spent [n])."""
    theta = np.asarray(posterior["theta"].values)[:, ::10]  # [C, K', D]
    ret = np.asarray(posterior["mean_return"].values)[:, ::10]
    c = theta.shape[0]
    return (theta.transpose(1, 0, 2).reshape(-1, theta.shape[-1]), ret.T.reshape(-1, 1),
            np.repeat(np.asarray(spent)[::10], c))


def print_rows(name: str, rows: list[dict]) -> None:
    """A run a line, then the method's summary over the runs (median and range)."""
    def med(values):
        v = [x for x in values if x is not None]
        return f"{np.median(v) / 1e6:.2f}M ({len(v)} of {len(values)})" if v else f"never (0 of {len(values)})"

    found = [r["found"] for r in rows]
    shares = [r["final_share"] for r in rows]
    distinct = [r["final_distinct"] for r in rows]
    print(f"  {name}: distinct optimal found median {np.median(found):.1f} [{min(found)}, {max(found)}]; "
          f"env steps to the first {med([r['first_found'] for r in rows])}, "
          f"to the {K_TH}nd {med([r['kth_found'] for r in rows])}; "
          f"final sample optimal {np.nanmean(shares):.2f} [{np.nanmin(shares):.2f}, {np.nanmax(shares):.2f}], "
          f"its distinct optimal median {np.median(distinct):.1f} [{min(distinct)}, {max(distinct)}]", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", choices=TASKS)
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(31, 39)))
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--no-pm", action="store_true", help="the default kernel's row only")
    ap.add_argument("--kernel", default=None, help="the first row's kernel (default: the model's, as the CLI runs it)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="its hyperparameters")
    args = ap.parse_args(argv)
    model = task(args.model)
    from smc_study import parse_set

    algo = default_algorithm(model, args.kernel, parse_set(args.set))
    rows = {"default": [], "pm": []}
    for seed in args.seeds:
        r, budget = ours(model, algo, seed, None, args.chains)
        rows["default"].append(r)
        if not args.no_pm:
            rows["pm"].append(ours(model, model.algorithm("pm"), seed, budget, args.chains)[0])
        for name, x in [("default", r)] + ([] if args.no_pm else [("pm", rows["pm"][-1])]):
            print(f"{args.model} seed {seed} {name:>8}: budget {budget:,}; found {x['found']} (first {x['first_found']}, "
                  f"{K_TH}nd {x['kth_found']}); final {x['final_size']} policies, {x['final_share']:.2f} optimal, "
                  f"{x['final_distinct']} distinct", flush=True)
    print(f"\n{args.model}: over {len(args.seeds)} seeds ({algo.kernel_name} {dict(algo.hyperparameters)} as the default)")
    for name, rs in rows.items():
        if rs:
            print_rows(name, rs)


if __name__ == "__main__":
    main()
