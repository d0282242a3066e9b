"""Pendulum-v1 from the prior: two searches that did not reach a swing-up (docs/continuous.md).

    python benchmarks/pendulum_search.py anneal --seed 11
    python benchmarks/pendulum_search.py es-langevin --seed 11 --temperature 50 --episodes 5 --steps 700

``anneal``: the exact correlated PM chain (exp-mean, rho 0.99, box:5 prior, 4 chains) run in
segments at T = 100, 50, 25, 12 (N = 5, sigma 0.1, 2000 steps each), then T = 5 (N = 20,
sigma 0.05, 1000 steps), each segment from the last one's final points. ``es-langevin``: the
Langevin kernel (``kernels.langevin.as_top_level_api``) with the drift an antithetic ES gradient
of the mean return / T (``--pairs`` pairs of ``--pair-episodes`` episodes at theta +- s eps, a
pair's two evaluations sharing their key), estimated with the point's own estimate: a function
of the state and its auxiliary variables, so the chain is exact (the kernel's docstring).
Printed: acceptance and the final policies' mean-action returns on 100 fresh episodes.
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
from cameo_mcmc.episodes.rollout import rollout
from cameo_mcmc.kernels import langevin
from cameo_mcmc.kernels.priors import as_log_prior

SCHEDULE = [(100.0, 5, 2000, 0.1), (50.0, 5, 2000, 0.1), (25.0, 5, 2000, 0.1), (12.0, 5, 2000, 0.1),
            (5.0, 20, 1000, 0.05)]  # (T, N, steps, sigma)


def _final(model, thetas, seed):
    return final_policies(model, np.asarray(thetas), jax.random.key(10**6 + seed), 100)["mean_action_return"].to_numpy()


def anneal(seed: int, prior: str = "box:5", rho: float = 0.99):
    pos, env = None, 0
    for i, (T, N, K, sig) in enumerate(SCHEDULE):
        model = models.get("pendulum", prior=prior)
        model.defaults.update(temperature=T, num_episodes=N, sigma=sig, correlation=rho)
        res = cm.sample(model.algorithm("pm"), jax.random.fold_in(jax.random.key(seed), i), num_chains=4,
                        num_steps=K, initial_positions=pos, progress=False)
        pos = res.final_state.position
        env += int(np.asarray(res.infos.env_steps).sum())
        print(f"  T = {T:5.1f}, N = {N}, {K} steps: acceptance {float(np.mean(np.asarray(res.infos.is_accepted))):.3f}, "
              f"final mean action {np.round(_final(model, pos, seed), 1)}, {env / 4:,.0f} env steps a chain", flush=True)


def es_langevin(seed, temperature, episodes, steps, pairs=8, pair_episodes=5, s=0.1, sigma=0.1, max_drift=3.0,
                prior="box:5", init_scale=0.3):
    model = models.get("pendulum")
    env, pol, D = model.env, model.policy, model.policy.num_params

    def estimate(key, th):
        k1, k2, k3 = jax.random.split(key, 3)
        log_u = jnp.mean(rollout(env, pol, th, k1, episodes).returns(1.0)) / temperature  # exp-mean: mean G / T
        eps = jax.random.normal(k2, (pairs, D))

        def pair(e, k):  # the pair's two evaluations share their key: common random numbers
            up = rollout(env, pol, th + s * e, k, pair_episodes).returns(1.0).mean()
            down = rollout(env, pol, th - s * e, k, pair_episodes).returns(1.0).mean()
            return (up - down) / (2 * s)

        return log_u, (jax.vmap(pair)(eps, jax.random.split(k3, pairs))[:, None] * eps).mean(0) / temperature

    algo = langevin.as_top_level_api(estimate, sigma, logprior_fn=as_log_prior(prior), max_drift=max_drift)
    key = jax.random.key(seed)
    state = jax.vmap(algo.init)(init_scale * jax.random.normal(jax.random.fold_in(key, 0), (4, D)),
                                jax.random.split(jax.random.fold_in(key, 1), 4))

    @jax.jit
    def run(state, key):
        def body(st, k):
            st, info = jax.vmap(algo.step)(jax.random.split(k, 4), st)
            return st, info.is_accepted
        return jax.lax.scan(body, state, jax.random.split(key, steps))

    state, accepted = run(state, jax.random.fold_in(key, 2))
    per_chain = steps * (episodes + 2 * pairs * pair_episodes) * env.max_steps
    print(f"  T = {temperature}, N = {episodes}, {steps} steps ({per_chain:,} env steps a chain): acceptance "
          f"{float(jnp.mean(accepted)):.3f}, final mean action {np.round(_final(model, state.position, seed), 1)}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("search", choices=("anneal", "es-langevin"))
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--temperature", type=float, default=50.0)
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--steps", type=int, default=700)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    print(f"pendulum, {args.search}, seed {args.seed}")
    if args.search == "anneal":
        anneal(args.seed)
    else:
        es_langevin(args.seed, args.temperature, args.episodes, args.steps)
    print(f"  {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
