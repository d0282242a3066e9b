"""Tempered SMC (``cm.smc``) over seeds: the final particles' quality, diversity and cost.

    python benchmarks/smc_study.py pendulum --seeds 31 32 33 34 35 36 37 38
    python benchmarks/smc_study.py acrobot --populations 4 --set num_particles=64 --seeds 1 2
    python benchmarks/smc_study.py deepsea --set num_particles=96   # examples/sparse_gymnax.py's DeepSea-20

For each seed: ``--populations`` independent populations (``cm.sample_smc``, the model's SMC
defaults overridden by ``--set NAME=VALUE``), then every final particle on 100 fresh episodes
(the mean action for a continuous task, as the ES peers are scored; the stochastic policy
otherwise): per seed the particles' median and best mean return, the share at the task's
threshold, the distinct share, the last level's acceptance, R-hat of the particles' stored
mean return across the populations (ArviZ), the final T (``target`` where every population
reached it, else each population's last level's: a budget may end the levels short), env
steps and wall time; with ``--validate`` the
validated best (chosen on 100 fresh episodes, scored on 100 others); with ``--first`` each
population's env steps to its first particle and to its particles' median at the target (the
particles scored after every step, not counted). Then over seeds: the
medians' mean with a t interval and the seeds that meet ``--median-target`` (default the
threshold) with >= 50 % distinct particles. ``--baseline``: exact PM chains (one a population, at
least 2) on SMC's own target at the seed's env steps: the comparison at one target and budget.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import arviz as az
import jax
import numpy as np
from best_policy import interval  # the mean with its t interval, as the other studies print it

import cameo_mcmc as cm
from cameo_mcmc import diagnostics

EVALUATION = 8101  # fold_in tag of the evaluation episodes' stream


def scorer(model):
    """thetas [P, D], key -> mean return of 100 fresh episodes each (mean action if continuous)."""
    policy = model.policy
    if getattr(model.env, "continuous", False) and hasattr(policy, "deterministic"):
        policy = dataclasses.replace(policy, deterministic=True)
    return jax.jit(jax.vmap(lambda th, k: cm.rollout(model.env, policy, th, k, 100).returns().mean()))


def start_variance(model, thetas, key, episodes: int = 200) -> tuple[float, float]:
    """Pendulum's final particles on ``episodes`` fresh episodes with recorded starts: the median
    over particles of the returns' sd, and the share of the return variance a pooled least-squares
    fit on the start (1, w, cos k a, sin k a, w cos k a, w sin k a for k <= 4; a the angle, w the
    angular velocity) explains on held-out episodes (what a control variate on the starts could
    remove)."""
    import jax.numpy as jnp

    env, policy = model.env, model.policy

    def run(theta, k):
        k_u, k_a, k_roll = jax.random.split(k, 3)
        u = jax.random.uniform(k_u, (episodes, env.reset_uniforms))
        a = jax.random.uniform(k_a, (episodes, env.max_steps, *policy.noise_shape))
        return cm.rollout(env, policy, theta, k_roll, episodes, action_uniforms=a, reset_uniforms=u).returns(), u

    g, u = jax.jit(jax.vmap(run))(jnp.asarray(thetas), jax.random.split(key, len(thetas)))
    g, u = np.asarray(g), np.asarray(u)
    angle, w = -np.pi + 2 * np.pi * u[..., 0], -1.0 + 2.0 * u[..., 1]
    cols = [np.ones_like(angle), w] + [f(k * angle) * c for k in range(1, 5) for f in (np.cos, np.sin)
                                        for c in (1.0, w)]
    x = np.stack(cols, -1)
    half = episodes // 2
    b, *_ = np.linalg.lstsq(x[:, :half].reshape(-1, x.shape[-1]), g[:, :half].reshape(-1), rcond=None)
    resid = g[:, half:] - x[:, half:] @ b
    return float(np.median(g.std(axis=1))), float(1.0 - resid.var(axis=1).mean() / g[:, half:].var(axis=1).mean())


def parse_set(items) -> dict:
    out = {}
    for item in items:
        name, _, value = item.partition("=")
        try:
            out[name] = int(value) if value.lstrip("-").isdigit() else float(value)
        except ValueError:
            out[name] = json.loads(value) if value.startswith("{") else value
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("--seeds", nargs="+", type=int, default=[31, 32, 33, 34, 35, 36, 37, 38])
    ap.add_argument("--populations", type=int, default=4)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="an smc hyperparameter: a number, a word, or a JSON object ({\"bins\": 16})")
    ap.add_argument("--median-target", type=float, default=None, help="default: the model's solved_threshold")
    ap.add_argument("--validate", action="store_true", help="also the validated best particle")
    ap.add_argument("--paths", action="store_true",
                    help="the cliff: each particle's greedy path, the edge / safe / no-goal shares (path_shares.py)")
    ap.add_argument("--first", action="store_true",
                    help="score every population's particles after each step (100 fresh episodes each, not counted): "
                         "the population's env steps to its first particle at the threshold and to a median there")
    ap.add_argument("--start-variance", action="store_true",
                    help="pendulum: the final particles' return sd over 200 fresh starts and the share of it the "
                         "start state explains (start_variance)")
    ap.add_argument("--baseline", action="store_true",
                    help="also exact PM chains (the model's pm) on SMC's own target (T, N, utility, prior) at the "
                         "seed's env steps, one chain a population: their final policies' median")
    args = ap.parse_args(argv)
    from diversity import task

    model = task(args.model)  # deepsea: bsuite's DeepSea-20 as examples/sparse_gymnax.py builds it
    algo = cm.smc(model, **parse_set(args.set))
    target = model.solved_threshold if args.median_target is None else args.median_target
    score = scorer(model)
    print(f"{model.name}: smc {dict(algo.hyperparameters)}; {args.populations} populations; target median >= "
          f"{target:g}", flush=True)
    print(f"{'seed':>5} {'env steps':>12} {'wall s':>7} {'median':>8} {'best':>8} {'share>=thr':>10} "
          f"{'distinct':>8} {'last acc':>8} {'R-hat':>6} {'final T':>9}" + (f" {'validated':>22}" if args.validate else ""),
          flush=True)
    medians, distinct_ok, validated, baseline = [], [], [], []
    for seed in args.seeds:
        t0 = time.perf_counter()
        firsts: dict = {}

        def first(p, state, row, env_steps, seed=seed):
            if (p, "median") in firsts:
                return
            k = jax.random.fold_in(jax.random.fold_in(jax.random.key(seed), EVALUATION + 1), env_steps)
            means = np.asarray(score(state.position, jax.random.split(k, state.position.shape[0])))
            for what, value in (("best", means.max()), ("median", np.median(means))):
                if value >= target and (p, what) not in firsts:
                    firsts[p, what] = env_steps

        r = cm.sample_smc(algo, jax.random.key(seed), num_populations=args.populations, progress=False,
                          callback=first if args.first else None)
        wall = time.perf_counter() - t0
        thetas = np.asarray(r.positions).reshape(-1, np.shape(r.positions)[-1])
        key = jax.random.fold_in(jax.random.key(seed), EVALUATION)
        means = np.asarray(score(thetas, jax.random.split(key, len(thetas))))
        distinct = np.mean([len(np.unique(np.asarray(p), axis=0)) / p.shape[0] for p in r.positions])
        kinds = r.levels["kind"]
        moved = [np.flatnonzero((kinds[c] >= 0) & (kinds[c] != 1)) for c in range(len(kinds))]  # not a growth
        last_acc = np.mean([r.levels["acceptance_rate"][c][m[-1]] for c, m in enumerate(moved)])
        rhat = float(az.rhat(np.asarray(r.mean_return))) if args.populations > 1 else float("nan")
        # the last level's T of each population (its target's where it got there: reached_target)
        ends = [r.levels["temperature"][c][np.sum(kinds[c] >= 0) - 1] for c in range(len(kinds))]
        final_t = "/".join(f"{t:.3g}" for t in ends) if not np.all(r.reached_target) else "target"
        medians.append(np.median(means))
        distinct_ok.append(distinct >= 0.5)
        line = (f"{seed:5d} {int(r.env_steps.sum()):12,d} {wall:7.0f} {np.median(means):8.1f} {means.max():8.1f} "
                f"{np.mean(means >= model.solved_threshold):10.2f} {distinct:8.2f} {last_acc:8.3f} {rhat:6.2f} "
                f"{final_t:>9}")
        idata = diagnostics.to_inference_data(r, model, seed=seed)
        if args.paths and model.name == "gridworld":  # the distinct shortest paths among the particles
            from cameo_mcmc.diagnostics import behaviour as bh

            moves, total = bh.count_shortest_paths(model.env)
            paths = bh.greedy_paths(model.env, model.policy, thetas)
            shortest = {tuple(p) for p in paths if p and p[-1] == model.env.goal and len(p) - 1 == moves}
            line += f" shortest paths {len(shortest)} of {total}"
        elif args.paths:
            from path_shares import shares

            per_population = shares(model, idata, 1)  # [population, (edge, safe, none)]
            edge, safe, none = per_population.mean(0)
            line += (f" paths edge {edge:.2f} safe {safe:.2f} none {none:.2f}; every population at the goal: "
                     f"{bool(np.all(per_population[:, 2] < 0.5))}, edge share per population "
                     f"{np.round(per_population[:, 0], 2).tolist()}")
        if args.first:
            got = {w: [firsts.get((p, w)) for p in range(args.populations)] for w in ("best", "median")}
            line += "".join(f" first {w} >= {target:g} at " + ", ".join("never" if x is None else f"{x / 1e6:.1f}M"
                                                                      for x in got[w]) for w in ("best", "median"))
        if args.start_variance:
            sd, r2 = start_variance(model, thetas, jax.random.fold_in(key, 2))
            line += f" return sd over starts {sd:.1f}, explained by the start {r2:.2f}"
        if args.validate:
            best = diagnostics.validated_best(idata, model, seed=seed, burn_in=0.0)
            if len(best):
                row = best.iloc[0]
                validated.append(row.validated_mean)
                line += f" {row.validated_mean:8.1f} [{row.validated_low:.1f}, {row.validated_high:.1f}]"
        if args.baseline:
            h = algo.hyperparameters
            pm = model.algorithm("pm", temperature=h["temperature"], num_episodes=h["num_episodes"],
                                 utility=h["utility"], prior=h["prior"])
            chains = cm.sample_budget(pm, jax.random.key(seed), num_chains=max(args.populations, 2),
                                      budget=int(r.env_steps.sum()))
            finals = np.asarray(chains.final_state.position)
            pm_means = np.asarray(score(finals, jax.random.split(jax.random.fold_in(key, 1), len(finals))))
            line += f" | exact PM, same target and env steps: final median {np.median(pm_means):.1f}"
            baseline.append(np.median(pm_means))
        print(line, flush=True)
    hits = int(np.sum((np.asarray(medians) >= target) & np.asarray(distinct_ok)))
    print(f"over {len(args.seeds)} seeds: particles' median {interval(medians)}; median >= {target:g} with >= 50 % "
          f"distinct in {hits} of {len(args.seeds)}" + (f"; validated best {interval(validated)}, >= "
                                                          f"{model.solved_threshold:g} in "
                                                          f"{int(np.sum(np.asarray(validated) >= model.solved_threshold))}"
                                                          if validated else "")
          + (f"; exact PM on the same target and env steps {interval(baseline)}, >= {target:g} in "
             f"{int(np.sum(np.asarray(baseline) >= target))}" if baseline else ""), flush=True)


if __name__ == "__main__":
    main()
