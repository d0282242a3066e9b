"""Cost of one curiosity pass (L of every episode, ``curiosity.errors``) against chunk size.

CartPole shapes: 8 chains x E episodes x 500 steps, the paper's Phi (150 hidden units). One
pass over 2 x 20 episodes per chain (the current point and the proposal, as CAMEO scores them)
is timed as two calls of 20 and as one fused call of 40, with time chunks capped at
``max_rows`` transitions over the whole batch (``chunked.masked_time_mean``). Medians of 9
interleaved repetitions.

    python benchmarks/curiosity_errors.py
"""

from __future__ import annotations

import pathlib
import sys


import jax
import jax.numpy as jnp

from cameo_mcmc.episodes import curiosity as cn
from cameo_mcmc.episodes.chunked import masked_time_mean
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # benchmarks/: timing
from timing import interleaved  # noqa: E402

B, H, D_OBS = 8, 500, 4


def main(reps: int = 9):
    cfg = cn.Curiosity()
    phis = jax.vmap(lambda k: cn.init(cfg, k, D_OBS, 2))(jax.random.split(jax.random.key(0), B))

    def make(max_rows):
        def one(st, obs, nobs, mask):
            def fn(s, o, no):
                return cn.step_errors(cfg, s.params, s, o, jnp.zeros(o.shape[:-1], jnp.int32), no, 2)
            return masked_time_mean(fn, st, (obs, nobs), mask, H, max_rows)
        return jax.jit(jax.vmap(one))

    def data(E):
        obs = jax.random.normal(jax.random.key(1), (B, E, H, D_OBS))
        return obs, obs + 0.1, jnp.ones((B, E, H), bool)

    d20, d40 = data(20), data(40)
    fns = {}
    for rows in (160, 320, 480, 800, 1600):
        f = make(rows)
        fns[(rows, "2 calls of 20")] = (lambda f: lambda: (f(phis, *d20), f(phis, *d20)))(f)
        fns[(rows, "1 call of 40")] = (lambda f: lambda: f(phis, *d40))(f)
    med = interleaved(fns, reps)
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}; {B} chains x 2 x 20 episodes x {H} steps")
    print(f"{'max_rows':>8} {'2 calls of 20':>14} {'1 call of 40':>13}")
    for rows in (160, 320, 480, 800, 1600):
        a, b = (1e3 * med[(rows, w)] for w in ("2 calls of 20", "1 call of 40"))
        print(f"{rows:8d} {a:11.1f} ms {b:10.1f} ms")


if __name__ == "__main__":
    main()
