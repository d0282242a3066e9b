"""What a user would pick instead: evosax's CMA-ES, OpenES, SimpleGA and ARS on our env, our
policy vector and our ``rollout``, at one chain's env-step budget, scored like our chains. On a
continuous task every candidate plays its mean action (``GaussianPolicy.mean_action``: what an
ES optimises), and the final policy is scored both ways (its mean action and the stochastic
policy the sampler samples).

    pip install -c constraints.txt -e '.[peers]'
    python benchmarks/peers.py cartpole --seeds 11 12 13 14 15 16 17 18 [--budget 1400000]

Each run: the ES's population of policy vectors (its default size), each candidate's fitness
the mean return of ``--episodes`` fresh episodes (evosax minimises: fitness = -mean return),
until the run has simulated ``--budget`` env steps (the env steps of one chain at the paper's
budget). Every ``--check-every`` generations the ES's mean policy is scored on 100 fresh
episodes, not counted in the budget: the env steps to the first solve. The final mean policy
is scored on 100 fresh episodes (the model's ``solved``). One untuned setting per ES: its
defaults (CMA-ES: initial std ``--init-std``), except OpenES (Adam 0.05, std 0.1: its default
SGD step barely moves in 1000 generations), ARS (Adam 0.05, std 0.1, its top half of the
directions) and SimpleGA (mutation std 0.1); the initial mean 0. Prints a row per ES and seed, then per ES
the solved fraction (90 % Wilson interval) and the median env steps to the first solve.
evosax's fitness shaping is its own (rank-based for OpenES): exact ties on the grids' plateaus
are its behaviour, not fixed here.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax
from evosax.algorithms import ARS, CMA_ES, Open_ES, SimpleGA

from cameo_mcmc.episodes.rollout import batched_rollout
from cameo_mcmc.study.statistics import wilson
from diversity import TASKS, Discoveries, final_sample, print_rows, task

PEERS = {"CMA-ES": CMA_ES, "OpenES": Open_ES, "SimpleGA": SimpleGA, "ARS": ARS, "MAP-Elites": None}


def run(model, name: str, seed: int, budget: int, episodes: int, check_every: int, init_std: float,
        tracks: bool = False):
    D = model.policy.num_params
    popsize = 4 + int(3 * np.log(D))
    if name in ("OpenES", "ARS"):
        popsize += popsize % 2  # their antithetic pairs need an even population
    if name == "CMA-ES":
        es = CMA_ES(population_size=popsize, solution=jnp.zeros(D))
    elif name in ("OpenES", "ARS"):  # evosax's default steps barely move: Adam 0.05, std 0.1
        es = PEERS[name](population_size=popsize, solution=jnp.zeros(D), optimizer=optax.adam(0.05),
                         std_schedule=optax.constant_schedule(0.1))
    else:
        es = SimpleGA(population_size=popsize, solution=jnp.zeros(D), std_schedule=optax.constant_schedule(0.1))
    params = es.default_params
    if hasattr(params, "std_init"):
        params = params.replace(std_init=init_std)
    key = jax.random.key(seed)
    play = model.policy.mean_action() if model.env.continuous else model.policy  # what the ES optimises
    score = batched_rollout(model.env, play, episodes, block=popsize)  # a generation per call
    check = batched_rollout(model.env, play, 100)
    spent = 0
    if name == "SimpleGA":  # a population-based ES starts from an evaluated population
        pop0 = init_std * jax.random.normal(jax.random.fold_in(key, 1), (popsize, D))
        traj0 = score(pop0, jax.random.split(jax.random.fold_in(key, 2), popsize))
        spent = int(jnp.sum(traj0.lengths))
        state = es.init(key, pop0, -traj0.returns(1.0).mean(-1), params)
    else:
        state = es.init(key, jnp.zeros(D), params)

    goal = getattr(model.env, "goal_on_termination", False)  # a candidate's episode ended at the goal

    @jax.jit
    def generation(state, k):
        k_ask, k_eval, k_tell = jax.random.split(k, 3)
        pop, state = es.ask(k_ask, state, params)
        traj = score(pop, jax.random.split(k_eval, popsize))
        ret = traj.returns(1.0).mean(-1)
        state, _ = es.tell(k_tell, pop, -ret, state, params)
        return state, jnp.sum(traj.lengths), jnp.any(traj.terminated) & goal, pop, traj.returns(1.0)

    def mean_policy(state):
        return es.get_mean(state) if name != "SimpleGA" else state.population[jnp.argmin(state.fitness)]

    def solved(state, k) -> tuple[bool, float]:
        ret = check(mean_policy(state)[None], k[None]).returns(1.0)[0]
        return bool(model.solved(ret)), float(ret.mean())

    gen, first, first_goal = 0, None, None
    found = Discoveries(model) if tracks else None
    t0 = time.perf_counter()
    while spent < budget:
        state, steps, reached, pop, returns = generation(state, jax.random.fold_in(key, 2 + gen))
        spent += int(steps)
        gen += 1
        if found is not None:
            found.add(np.asarray(pop), np.asarray(returns), spent)
        if first_goal is None and bool(reached):
            first_goal = spent
        if first is None and gen % check_every == 0 and solved(state, jax.random.fold_in(key, 10**6 + gen))[0]:
            first = spent
    ok, final = solved(state, jax.random.fold_in(key, 10**7))
    out = dict(gens=gen, env=spent, solved=ok, ret=final, first=first, first_goal=first_goal, wall=time.perf_counter() - t0,
               theta=np.asarray(mean_policy(state)))
    if found is not None:  # the final sample: the ES's mean policy
        final_row = final_sample(model, out["theta"][None], jax.random.fold_in(key, 10**7), mean_action=True)
        out.update({**found.summary(), **{f"final_{k}": v for k, v in final_row.items()}})
    if model.env.continuous:  # the same final theta as the stochastic policy the sampler samples
        stochastic = batched_rollout(model.env, model.policy, 100)
        out["ret_stochastic"] = float(stochastic(mean_policy(state)[None], jax.random.fold_in(key, 10**7)[None])
                                      .returns(1.0).mean())
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", choices=TASKS)
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(11, 19)))
    ap.add_argument("--budget", type=int, default=1_400_000)
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--check-every", type=int, default=5)
    ap.add_argument("--init-std", type=float, default=0.35)
    ap.add_argument("--peers", nargs="+", default=[p for p in PEERS if p != "MAP-Elites"], choices=list(PEERS))
    ap.add_argument("--diversity", action="store_true",
                    help="also track the distinct optimal behaviours found (benchmarks/diversity.py); always on for "
                         "MAP-Elites")
    args = ap.parse_args(argv)
    model = task(args.model)
    print(f"{args.model}: {args.budget:,} env steps a run, {args.episodes} episodes per candidate, seeds {args.seeds}")
    print(f"{'peer':>9} {'seed':>5} {'gens':>6} {'final return':>12} {'solved':>6} {'first solve (env steps)':>24} {'s':>5}")
    rows = {}
    for name in args.peers:
        for seed in args.seeds:
            if name == "MAP-Elites":
                from map_elites import run_map_elites  # the qd extra (qdax)

                r = run_map_elites(model, seed, args.budget, args.episodes, args.check_every, args.init_std)
            else:
                r = run(model, name, seed, args.budget, args.episodes, args.check_every, args.init_std,
                        tracks=args.diversity)
            rows.setdefault(name, []).append(r)
            first = f"{r['first']:,}" if r["first"] is not None else "never"
            print(f"{name:>9} {seed:>5} {r['gens']:>6} {r['ret']:>12.1f} {str(r['solved']):>6} {first:>24} "
                  f"{r['wall']:>5.0f}", flush=True)
    print("\nper peer: solved fraction (90 % Wilson interval), median env steps to the first solve")
    for name, rs in rows.items():
        k, n = sum(r["solved"] for r in rs), len(rs)
        _, lo, hi = wilson(k, n)
        firsts = [r["first"] for r in rs if r["first"] is not None]
        med = f"{np.median(firsts) / 1e6:.2f}M ({len(firsts)} of {n} solved at a check)" if firsts else "none solved"
        print(f"  {name:>9}: {k}/{n} = {k / n:.0%} [{lo:.0%}, {hi:.0%}]; {med}")
    tracked = {name: rs for name, rs in rows.items() if "found" in rs[0]}
    if tracked:
        print("\nper peer: distinct optimal behaviours (benchmarks/diversity.py)")
        for name, rs in tracked.items():
            print_rows(name, rs)


if __name__ == "__main__":
    main()
