"""QDax's MAP-Elites as a peer (``benchmarks/peers.py --peers MAP-Elites``; the ``qd`` extra).

    pip install -c constraints.txt -e '.[qd]' && pip install --no-deps qdax==0.5.0
    python benchmarks/peers.py cliff --peers MAP-Elites --seeds 31 32 33 34 35 36 37 38 --budget B

Our env, policy vector and ``batched_rollout``, the same env-step budget and scoring as the ES
peers: a candidate's fitness is the mean return of ``--episodes`` fresh episodes (its mean action
on a continuous task, as the ES play), its descriptor one a user would pick:

- the grids: the mean row and the mean column of the cells its episodes visit, each scaled to
  [0, 1] (an archive of 10 x 10 cells): the edge and the safe paths of the cliff sit rows apart;
- DeepSea: the column its episodes reach at the bottom row, scaled to [0, 1] (20 cells): the
  treasure is at the last;
- the continuous tasks: its mean action's episode from the standard start labelled as our
  behaviour labels (``diagnostics.behaviour.continuous_behaviour``): the first move (L, R, or
  stuck) and the number of swings before the flag (0-7), an archive of 3 x 8 cells.

The emitter is MAP-Elites' Iso+LineDD variation (``isoline_variation``, iso sigma 0.05, line
sigma 0.1, Vassiliades & Mouret 2018) on 256 parents a generation drawn uniformly from the archive;
the first 256 candidates are N(0, init_std^2). Every ``--check-every`` generations the archive's
best elite is scored on 100 fresh episodes (not counted): the env steps to the first solve.
Discoveries (``benchmarks/diversity.py``) read every evaluated candidate; the final sample is the
archive's elites.
"""

from __future__ import annotations

import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from qdax.core.containers.mapelites_repertoire import compute_euclidean_centroids
from qdax.core.emitters.mutation_operators import isoline_variation
from qdax.core.emitters.standard_emitters import MixingEmitter
from qdax.core.map_elites import MAPElites

from cameo_mcmc.envs.grids import GridWorld
from cameo_mcmc.episodes.rollout import batched_rollout
from diversity import Discoveries, behaviour, final_sample, is_deep_sea

BATCH = 256


def descriptors(model, thetas: np.ndarray, traj) -> tuple[np.ndarray, tuple[int, ...]]:
    """``[B, 2]`` in [0, 1] and the archive's grid shape (module docstring)."""
    env = model.env
    if isinstance(env, GridWorld):  # on the device: only [B, 2] comes back, not the [B, E, H, obs] episodes
        return np.asarray(_grid_descriptor(env, traj.obs, traj.mask)), (10, 10)
    if is_deep_sea(env):
        return np.asarray(_deep_sea_descriptor(env.env.size, traj.obs, traj.mask)), (env.env.size,)
    labels = [s or "stuck" for s in behaviour(model, thetas)]
    first = {"L": 1 / 6, "R": 5 / 6}
    d = np.asarray([[first.get(s[0], 0.5), (min(int(s[1:]), 7) + 0.5) / 8 if s != "stuck" else 1 / 16]
                    for s in labels], np.float32)
    return d, (3, 8)


@partial(jax.jit, static_argnums=0)
def _grid_descriptor(env: GridWorld, obs, mask):
    """The mean row and column of the visited cells, each in [0, 1]: ``[B, 2]``."""
    rows, cols = jnp.divmod(env.index_from_obs(obs), env.ncols)
    n = jnp.maximum(mask.sum((1, 2)), 1)
    d = jnp.stack([(rows * mask).sum((1, 2)) / n / max(env.nrows - 1, 1),
                   (cols * mask).sum((1, 2)) / n / max(env.ncols - 1, 1)], axis=1)
    return jnp.clip(d, 0.0, 1.0)


@partial(jax.jit, static_argnums=0)
def _deep_sea_descriptor(size: int, obs, mask):
    """The mean over a candidate's episodes of the column at the bottom row, in [0, 1]: ``[B, 1]``."""
    cell = jnp.argmax(obs, axis=-1)  # the one-hot (row, column) the policy saw, [B, E, H]
    bottom = (cell // size == size - 1) & (obs.max(-1) > 0) & (mask > 0)
    column = jnp.max(jnp.where(bottom, cell % size, 0), axis=-1)
    return (jnp.mean(column, axis=1) / (size - 1))[:, None].astype(jnp.float32)


def run_map_elites(model, seed: int, budget: int, episodes: int, check_every: int, init_std: float) -> dict:
    """One MAP-Elites run at ``budget`` env steps: the ES rows' fields, the discoveries and the
    final archive's share of optimal policies."""
    D = model.policy.num_params
    key = jax.random.key(seed)
    play = model.policy.mean_action() if model.env.continuous else model.policy
    score = batched_rollout(model.env, play, episodes, block=BATCH)
    check = batched_rollout(model.env, play, 100)
    variation = partial(isoline_variation, iso_sigma=0.05, line_sigma=0.1)
    emitter = MixingEmitter(mutation_fn=lambda x, k: (x, k), variation_fn=variation, variation_percentage=1.0,
                            batch_size=BATCH)
    me = MAPElites(scoring_function=None, emitter=emitter, metrics_function=lambda repertoire: {})
    ask, tell = jax.jit(me.ask), jax.jit(me.tell)
    found = Discoveries(model)

    def evaluate(thetas, k):
        traj = score(thetas, jax.random.split(k, thetas.shape[0]))
        returns = np.asarray(traj.returns(1.0))
        desc, shape = descriptors(model, np.asarray(thetas), traj)
        return returns, desc, shape, int(np.asarray(traj.lengths).sum())

    t0 = time.perf_counter()
    pop0 = init_std * jax.random.normal(jax.random.fold_in(key, 1), (BATCH, D))
    returns, desc, shape, spent = evaluate(pop0, jax.random.fold_in(key, 2))
    found.add(np.asarray(pop0), returns, spent)
    centroids = compute_euclidean_centroids(shape, 0.0, 1.0)
    repertoire, emitter_state, _ = me.init_ask_tell(pop0, jnp.asarray(returns.mean(1)), jnp.asarray(desc), centroids,
                                                    jax.random.fold_in(key, 3))
    gen, first = 0, None
    while spent < budget:
        k = jax.random.fold_in(key, 10 + gen)
        pop, extra = ask(repertoire, emitter_state, k)
        returns, desc, _, steps = evaluate(pop, jax.random.fold_in(k, 1))
        spent += steps
        gen += 1
        found.add(np.asarray(pop), returns, spent)
        repertoire, emitter_state, _ = tell(pop, jnp.asarray(returns.mean(1)), jnp.asarray(desc), repertoire,
                                            emitter_state, extra_info=extra)
        if first is None and gen % check_every == 0:
            best = repertoire.genotypes[jnp.argmax(repertoire.fitnesses.reshape(-1))]
            ret = check(best[None], jax.random.fold_in(key, 10**6 + gen)[None]).returns(1.0)[0]
            first = spent if bool(model.solved(ret)) else None
    filled = np.isfinite(np.asarray(repertoire.fitnesses).reshape(-1))
    elites = np.asarray(repertoire.genotypes)[filled]
    best = np.asarray(repertoire.genotypes)[int(np.argmax(np.asarray(repertoire.fitnesses).reshape(-1)))]
    ret = np.asarray(check(jnp.asarray(best)[None], jax.random.fold_in(key, 10**7)[None]).returns(1.0)[0])
    final = final_sample(model, elites, jax.random.fold_in(key, 10**7 + 1), mean_action=True)
    return dict(gens=gen, env=spent, solved=bool(model.solved(ret)), ret=float(ret.mean()), first=first,
                first_goal=None, wall=time.perf_counter() - t0, theta=best,
                **found.summary(), **{f"final_{k}": v for k, v in final.items()})
