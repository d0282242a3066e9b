"""Cost of one MCwM step (the paper's Algorithm 1) against its bare rollouts and gymnasium.

In one run, for 8 chains x N = 20 episodes on cartpole (and acrobot; the paper preset), at two places in
parameter space (prior draws of theta: short episodes; a balancing controller: 500-step
episodes for the current point):
  step   jit(vmap(kernel.step)) of ``cameo_mcmc.mcwm`` with the model's defaults;
  bare   jit(vmap(rollout)) of exactly the 2N episodes that step simulates (same thetas,
         same keys, so the same env steps): the floor a step cannot go below;
  gym    a faithful gymnasium + numpy implementation of Algorithm 1 (propose, 2N episodes
         in a Python loop, log-sum-exp, accept), the way the paper's authors would run it.
Then the CAMEO step (Algorithm 2) with evaluation="rollout" (2N episodes) and
"bootstrap" (N episodes, plus N for the chains whose IS weights fell below the ESS
threshold), each against the bare rollouts of exactly the episodes it simulates, at the
model's sigma and at sigma = 0.02 (where the weights hold up and the bootstrap saves work).
"step/mcwm" compares with the MCwM step at the model's sigma.

    python benchmarks/mh_step.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
from scipy.special import logsumexp

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.keys import stream
from cameo_mcmc.episodes.controllers import cartpole_balancer
from summary import record

GYM_IDS = {"cartpole": "CartPole-v1", "acrobot": "Acrobot-v1"}


def median_time(fn, reps):
    jax.block_until_ready(fn(0))
    times = []
    for r in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(r + 1))
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def start_thetas(model, where, chains):
    if where == "balancing":
        base = cartpole_balancer(model.policy, gain=2.0)
        noise = 0.01 * np.random.default_rng(0).standard_normal((chains, base.size))
        return jnp.asarray(base + noise, jnp.float32)
    return jax.vmap(model.policy.init)(jax.random.split(jax.random.key(5), chains))


def jax_step_and_bare(model, thetas, reps, kernel="mcwm", sigma=None):
    """Median time of one vmapped kernel step, and of the bare rollouts it simulates."""
    C = thetas.shape[0]
    h = dict(model.defaults)
    if sigma is not None:
        h["sigma"] = sigma
    if kernel == "mcwm":
        alg = cm.mcwm(model, sigma=h["sigma"])
    else:
        alg = cm.cameo(model, evaluation=kernel.split("-")[1], sigma=h["sigma"])
    states = jax.jit(jax.vmap(alg.init))(thetas, jax.random.split(jax.random.key(0), C))
    step = jax.jit(jax.vmap(alg.step))

    def run_step(r):
        return step(jax.random.split(jax.random.key(100 + r), C), states)

    _, info = run_step(1)
    fallback = getattr(info, "used_fallback", None)
    bootstrap = kernel == "cameo-bootstrap"
    # The same episodes, reproduced from the kernels' documented key use: the proposal's N
    # (for bootstrap only where the step fell back) and the current point's N.
    N, sigma = h["num_episodes"], h["sigma"]

    def bare_one(key, theta, active):
        key_proposal, _ = jax.random.split(key)
        key_estimate, key_refresh = jax.random.split(stream(key, "estimate"))  # the kernels' key use
        proposal = theta + sigma * jax.random.normal(key_proposal, theta.shape)
        a = cm.rollout(model.env, model.policy, proposal, key_estimate, N, active=active)
        b = cm.rollout(model.env, model.policy, theta, key_refresh, N)
        return a.returns(), b.returns(), a.lengths.sum() + b.lengths.sum()

    bare = jax.jit(jax.vmap(bare_one))
    active = fallback if bootstrap else jnp.ones(C, bool)

    def run_bare(r):
        return bare(jax.random.split(jax.random.key(100 + r), C), thetas, active)

    t_step = median_time(run_step, reps)
    t_bare = median_time(run_bare, reps)
    if kernel == "mcwm":
        env_steps = int(info.proposal_aux.env_steps.sum() + info.current_aux.env_steps.sum())
    else:
        env_steps = int(info.env_steps.sum())
    assert env_steps == int(run_bare(1)[2].sum()), "bare rollouts must simulate the same steps"
    fell_back = float(np.mean(fallback)) if bootstrap else float("nan")
    return t_step, t_bare, env_steps, fell_back


def gym_algorithm1(model, thetas, steps, seed=0):
    """Algorithm 1 in gymnasium + numpy: the reference implementation, one chain after another."""
    h = model.defaults
    N, T, sigma, gamma = h["num_episodes"], h["temperature"], h["sigma"], h["gamma"]
    env = gym.make(GYM_IDS[model.name])
    rng = np.random.default_rng(seed)
    policy = model.policy
    log_prior = lambda th: -np.mean(np.where(np.abs(th) > 1, (th**2 - 1) ** 2, 0.0))  # noqa: E731

    def log_utility(theta):
        G, n = np.empty(N), 0
        for i in range(N):
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
            done, g, t = False, 0.0, 0
            while not done:
                logits = policy.numpy_logits(theta, obs)
                p = np.exp(logits - logits.max())
                p /= p.sum()
                a = int(min((rng.random() > np.cumsum(p)[:-1]).sum(), len(p) - 1))
                obs, r, term, trunc, _ = env.step(a)
                g += gamma**t * r
                t += 1
                done = term or trunc
            G[i], n = g, n + t
        return logsumexp(G / T) - np.log(N), n

    thetas = np.asarray(thetas, np.float64).copy()
    env_steps = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        for c in range(len(thetas)):
            prop = thetas[c] + sigma * rng.standard_normal(thetas.shape[1])
            lu_cur, n1 = log_utility(thetas[c])
            lu_new, n2 = log_utility(prop)
            env_steps += n1 + n2
            if np.log(rng.random()) < lu_new + log_prior(prop) - lu_cur - log_prior(thetas[c]):
                thetas[c] = prop
    return (time.perf_counter() - t0) / steps, env_steps / steps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--chains", type=int, default=8)
    ap.add_argument("--summary", help="append the headline figures to this file (cameo-mcmc bench)")
    args = ap.parse_args(argv)
    reps = 5 if args.quick else 11
    gym_steps = 1 if args.quick else 3
    C = args.chains
    print(f"jax {jax.__version__}, {C} chains x 20 episodes, medians of {reps} JAX runs, "
          f"{gym_steps} gymnasium step(s)")
    head = (f"{'model':9} {'theta':10} {'env st/step':>11} {'step ms':>9} {'bare ms':>9} "
            f"{'step/bare':>9} {'gym ms':>9} {'gym/step':>9}")
    print(head)
    print("-" * len(head))
    rows = []
    for name in ("cartpole", "acrobot"):
        model = models.get(name, preset="paper")  # the paper's Algorithm 1: N = 20, T = 1, box prior
        for where in (("prior", "balancing") if name == "cartpole" else ("prior",)):
            thetas = start_thetas(model, where, C)
            t_step, t_bare, n, _ = jax_step_and_bare(model, thetas, reps)
            t_gym, n_gym = gym_algorithm1(model, thetas, gym_steps)
            rows.append((name, where, "mcwm", n, t_step, t_bare, t_gym))
            print(f"{name:9} {where:10} {n:11d} {t_step * 1e3:9.2f} {t_bare * 1e3:9.2f} "
                  f"{t_step / t_bare:9.2f} {t_gym * 1e3:9.0f} {t_gym / t_step:9.0f}"
                  f"   (gym: {n_gym:.0f} env steps/step)")
            record(args.summary, f"MCwM step {name} {where}: / bare rollouts", t_step / t_bare, goal="~1x")
            record(args.summary, f"MCwM step {name} {where}: gymnasium Alg. 1 / step", t_gym / t_step,
                   goal=">= 100x")

    print("\nCAMEO steps (curiosity network trained 5 Adam steps of 256 transitions per MH step):")
    head = (f"{'model':9} {'theta':10} {'kernel':16} {'sigma':>5} {'env st/step':>11} {'step ms':>9} "
            f"{'bare ms':>9} {'step/bare':>9} {'step/mcwm':>9} {'fallback':>8}")
    print(head)
    print("-" * len(head))
    for name in ("cartpole", "acrobot"):
        model = models.get(name, preset="paper")  # the paper's Algorithm 1: N = 20, T = 1, box prior
        for where in (("prior", "balancing") if name == "cartpole" else ("prior",)):
            thetas = start_thetas(model, where, C)
            t_mcwm = [r for r in rows if r[:3] == (name, where, "mcwm")][0][4]
            sigma = model.defaults["sigma"]
            # The bootstrap saves episodes only while the IS weights hold up: also measured
            # with a proposal scale small enough for that (sigma = 0.02).
            for kernel, s in (("cameo-rollout", sigma), ("cameo-bootstrap", sigma),
                              ("cameo-rollout", 0.02), ("cameo-bootstrap", 0.02)):
                t_step, t_bare, n, fb = jax_step_and_bare(model, thetas, reps, kernel, sigma=s)
                rows.append((name, where, f"{kernel}@{s}", n, t_step, t_bare, float("nan")))
                print(f"{name:9} {where:10} {kernel:16} {s:5.2f} {n:11d} {t_step * 1e3:9.2f} "
                      f"{t_bare * 1e3:9.2f} {t_step / t_bare:9.2f} {t_step / t_mcwm:9.2f} {fb:8.2f}")
                if kernel == "cameo-rollout" and s == sigma:
                    record(args.summary, f"CAMEO step {name} {where} (Phi 150 units): / bare", t_step / t_bare,
                           goal="<= 3x" if (name, where) == ("cartpole", "balancing") else "")
    return rows


if __name__ == "__main__":
    main()
