"""A dropped candidate for the cliff's main job: the radius-relative multi-scale random walk.

On the cliff about half of the default chains stay on the -100 stay-at-start plateau: under
the flat prior |theta| diffuses, the policy turns deterministic, and sigma = 0.5 moves stop
changing its behaviour (acceptance ~1). This probe's kernel scales each move with the
current radius, so a move changes the behaviour as much at |theta| = 80 as at the start:

    theta' = theta + lam * r(theta) * z,   r(theta) = max(|theta|, sigma sqrt(d)) / sqrt(d),

with lam drawn uniformly from ``--scales`` each step (a state-independent mixture, each
component its own MH step) and the Hastings term of the state-dependent scale,
log q(theta | theta') - log q(theta' | theta) = d log(s / s') - |theta' - theta|^2 (1/s'^2 - 1/s^2) / 2.
Scale-invariant moves under a flat prior let |theta| run away (to 1e19 on the plateau in a
first try), so the prior is a proper ``normal:S``. The exact pseudo-marginal chain otherwise
as the main job's: the paper's utility, N = 20, ``--temperature``, 4 chains x 8000 steps.

    python benchmarks/relative_scale_probe.py --prior normal:10 --scales 1 0.3 0.1 0.03 --temperature 0.5

Prints per seed the chains solved in mean (final policy on 100 fresh episodes, within one
move of the shortest path), those whose final policy reaches the goal in most episodes, the
final mean returns, acceptance and |theta|. Figures and the verdict: docs/status.md.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from blackjax.base import SamplingAlgorithm

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics.behaviour import final_policies
from cameo_mcmc.episodes.estimators import UtilityEstimator
from cameo_mcmc.kernels import pseudo_marginal as pmk
from cameo_mcmc.kernels.base import with_model
from cameo_mcmc.kernels.priors import as_log_prior


def multiscale(model, sigma: float, scales, prior: str, temperature: float):
    d = model.policy.num_params
    r0 = sigma * np.sqrt(d)
    scales = jnp.asarray(scales, jnp.float32)
    est = UtilityEstimator(model.env, model.policy, 20, temperature, 1.0, "mean-exp")
    logprior = as_log_prior(prior)

    def init(position, key):
        return pmk.init(position, key, est, logprior, True)

    def step(key, state):
        k_move, k_accept = jax.random.split(key)
        k_estimate = jax.random.fold_in(key, 7)
        lam = scales[jax.random.randint(jax.random.fold_in(key, 3), (), 0, len(scales))]
        scale = lambda th: lam * jnp.maximum(jnp.linalg.norm(th), r0) / np.sqrt(d)  # noqa: E731
        s0 = scale(state.position)
        new = state.position + s0 * jax.random.normal(k_move, state.position.shape)
        s1 = scale(new)
        sq = jnp.sum((new - state.position) ** 2)
        log_hastings = d * (jnp.log(s0) - jnp.log(s1)) - 0.5 * sq * (1 / s1**2 - 1 / s0**2)
        log_est, aux = pmk.call_estimator(est, True, k_estimate, new)
        proposed = pmk.PseudoMarginalState(new, log_est, jnp.asarray(logprior(new), jnp.float32), aux, ())
        return pmk.accept(k_accept, state, proposed, False, log_hastings)

    return with_model(SamplingAlgorithm(init, step), model, "pm", {})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--prior", default="normal:10")
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0, 0.3, 0.1, 0.03])
    ap.add_argument("--temperature", type=float, default=0.5)
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[11, 12, 13, 14])
    args = ap.parse_args(argv)
    model = models.get("cliff")
    totals = [0, 0]
    for seed in args.seeds:
        t = time.perf_counter()
        algo = multiscale(model, 0.5, args.scales, args.prior, args.temperature)
        res = cm.sample(algo, jax.random.key(seed), num_chains=4, num_steps=args.steps, progress=False)
        fin = final_policies(model, np.asarray(res.positions[:, -1]), jax.random.key(10_000 + seed), 100)
        solved, goal = int(fin["solved_in_mean"].sum()), int((fin["goal_rate"] > 0.5).sum())
        totals[0] += solved
        totals[1] += goal
        acc = np.asarray(res.infos.is_accepted).mean(1)
        norms = np.linalg.norm(np.asarray(res.positions[:, -1]), axis=1)
        print(f"T = {args.temperature:g}, {args.prior}, scales {args.scales}, seed {seed}: solved {solved}/4, "
              f"reach the goal {goal}/4, final returns {np.round(fin['mean_return'].values, 1).tolist()}, "
              f"acceptance {acc.round(2).tolist()}, |theta| {norms.round(0).tolist()}, "
              f"{time.perf_counter() - t:.0f} s", flush=True)
    n = 4 * len(args.seeds)
    print(f"solved {totals[0]}/{n}, reaching the goal {totals[1]}/{n}")


if __name__ == "__main__":
    main()
