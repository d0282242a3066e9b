"""Novelty of the states a point's episodes visit: the curiosity term of CAMEO (docs/design.md §4).

An estimator is a frozen dataclass (its settings) with a state that is a pytree and four pure
functions:

- ``init(rng_key) -> state``;
- ``summary(state, traj) -> S``: what the estimator keeps of one point's N episodes ``[N, H]``
  (a pytree of fixed shape; a function of the episodes alone, so the chain can store it with
  its current point);
- ``bonus(state, S) -> B``: the point's novelty under the estimator of this step;
- ``update(state, rng_key, S) -> state``: fed with the summaries of P points (leading axis
  ``[P]``: every chain's current point for a shared estimator, one chain's for a per-chain one).

A point's visited states are the observations its actions were taken in and each episode's
final observation (on the grids: the goal or the pit cell an episode ends in).

- ``Counts`` (Bellemare et al. 2016; Tang et al. 2017): visit counts n over a discrete key of
  the observation; S = which keys the N episodes visited; B = sum over them of 1 / sqrt(1 + n).
  An update adds, for each key, the number of the P points that visited it. Keys: the grids'
  cell (``env.index_from_obs``), a user's ``key_fn``, a grid of ``bins`` equal cells per
  dimension over a bounded observation box (``BoxGrid``: the env's ``obs_low`` / ``obs_high``;
  for low-dimensional continuous observations, where SimHash's hyperplanes through the origin
  cut few cells), or SimHash (Tang et al. 2017, "#Exploration"): the sign pattern of ``bits``
  fixed random projections of the observation, one of 2^bits keys.
- ``RND`` (random network distillation; Burda, Edwards, Storkey & Klimov 2019): a fixed random
  target network f and a predictor f_hat (1 x 150 ReLU, the paper's Phi) trained with optax to
  match it on the visited states; e(s) = mean_d (f_hat(s) - f(s))^2 falls where the predictor
  has been trained, as a count does, on any observation space. S = every s-th visited state,
  s the smallest stride that leaves at most ``bonus_rows`` (a fixed subsample: the predictor's
  pass is most of the step's cost); B = the mean of e over S divided by a running mean of e
  over the training batches (RND's normalised intrinsic reward; B = 1 before the first
  update); the predictor takes ``train_steps`` Adam steps an update on a systematic sample of
  at most ``batch_size`` of the P points' S rows. Observations are standardised with running
  statistics. The defaults (64 rows a point, one Adam step of 256 rows: 4 chains' rows all
  trained on once) keep a step under 2x its bare rollouts (docs/benchmarks.md); 256 rows and
  5 steps cost 3.3-3.8x.
- ``Forward``: the paper's next-state Phi (``curiosity.py``); S = the episodes; B = the mean
  over the episodes of Phi's prediction error L.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..envs.base import Array, Environment
from . import curiosity as forward_net
from .rollout import Trajectories

KINDS = ("counts", "rnd", "forward")
VISIT_CHUNK = 25  # time steps a chunk of ``Counts.visited`` hashes at once


def visited_states(traj: Trajectories) -> tuple[Array, Array]:
    """``(obs [..., H + 1, d], valid [..., H + 1])``: the observations acted in, then the final one."""
    obs = jnp.concatenate([traj.obs, traj.final_obs[..., None, :]], axis=-2)
    valid = jnp.concatenate([traj.mask, jnp.ones(traj.mask.shape[:-1] + (1,), bool)], axis=-1)
    return obs, valid


def _rows(traj: Trajectories) -> tuple[Array, Array]:
    """Every visited state of a batch of episodes (any leading axes) as ``([M, d], [M])``."""
    obs, valid = visited_states(traj)
    return obs.reshape(-1, obs.shape[-1]), valid.reshape(-1)


# --- counts ------------------------------------------------------------------------------------


class CountsState(NamedTuple):
    counts: Array  # [num_keys] float32: for each key, how many points visited it
    projection: Array  # [obs_size, bits] SimHash's fixed projection ([obs_size, 0] for other keys)


def simhash(projection: Array, obs: Array) -> Array:
    """SimHash key of ``obs [..., d]``: sum_i 2^i [obs . A_i > 0], in [0, 2^bits)."""
    bits = (obs @ projection > 0).astype(jnp.int32)
    return jnp.sum(bits * (2 ** jnp.arange(projection.shape[-1], dtype=jnp.int32)), axis=-1)


@dataclass(frozen=True)
class BoxGrid:
    """The key of ``obs [..., d]`` on a grid of ``bins`` equal cells per dimension over the box
    [low, high] (outside it: the nearest cell): sum_i bins^i * cell_i, in [0, bins^d)."""

    low: tuple
    high: tuple
    bins: int

    def __post_init__(self):
        if not (isinstance(self.bins, int) and self.bins >= 2):
            raise ValueError(f"bins must be an integer >= 2, got {self.bins!r}")
        if len(self.low) != len(self.high) or not self.low:
            raise ValueError("low and high must be non-empty and of one length")
        if self.num_keys > 2**20:
            raise ValueError(f"bins^d = {self.bins}^{len(self.low)} keys is over 2^20: use fewer bins, a key_fn "
                             f"or SimHash (bits)")

    @property
    def num_keys(self) -> int:
        return int(self.bins) ** len(self.low)

    def __call__(self, obs: Array) -> Array:
        low, high = jnp.asarray(self.low, jnp.float32), jnp.asarray(self.high, jnp.float32)
        cell = jnp.floor((obs - low) / (high - low) * self.bins).astype(jnp.int32)
        cell = jnp.clip(cell, 0, self.bins - 1)
        return jnp.sum(cell * self.bins ** jnp.arange(len(self.low), dtype=jnp.int32), axis=-1)


@dataclass(frozen=True)
class Counts:
    """Visit counts over ``num_keys`` discrete keys; ``key_fn(obs [..., d]) -> int32 [...]``, or
    SimHash with ``bits`` projections when ``key_fn`` is None."""

    obs_size: int
    num_keys: int
    key_fn: Callable[[Array], Array] | None = None
    bits: int = 0
    name: str = field(default="counts", init=False)

    def __post_init__(self):
        if self.key_fn is None and not (isinstance(self.bits, int) and 1 <= self.bits <= 20):
            raise ValueError(f"counts without a key_fn hash observations with SimHash: bits must be an "
                             f"integer in [1, 20], got {self.bits!r}")
        if self.key_fn is not None and not callable(self.key_fn):
            raise ValueError(f"key_fn must be a callable obs -> int key, got {self.key_fn!r}")
        if not (isinstance(self.num_keys, int) and self.num_keys >= 1):
            raise ValueError(f"num_keys must be an integer >= 1, got {self.num_keys!r}")

    def init(self, rng_key: Array) -> CountsState:
        projection = jax.random.normal(rng_key, (self.obs_size, self.bits if self.key_fn is None else 0))
        return CountsState(jnp.zeros(self.num_keys, jnp.float32), projection)

    def keys(self, state: CountsState, obs: Array) -> Array:
        k = self.key_fn(obs) if self.key_fn is not None else simhash(state.projection, obs)
        return jnp.clip(jnp.asarray(k, jnp.int32), 0, self.num_keys - 1)

    def visited(self, state: CountsState, traj: Trajectories) -> Array:
        """``[num_keys]`` 1.0 where some episode of ``traj`` (leading axes ``[N]``) visited the key."""
        H, d = traj.mask.shape[-1], traj.obs.shape[-1]
        c = min(H, VISIT_CHUNK)
        n = -(-H // c)
        obs = jnp.pad(traj.obs.reshape(-1, H, d), ((0, 0), (0, n * c - H), (0, 0)))
        mask = jnp.pad(traj.mask.reshape(-1, H), ((0, 0), (0, n * c - H)))
        out = jnp.zeros(self.num_keys, jnp.float32).at[self.keys(state, traj.final_obs).reshape(-1)].set(1.0)
        # Episodes are a prefix of the horizon: only the chunks up to the longest one hold steps
        # (vmapped over chains, the loop runs to the longest of all chains'), so the padded steps
        # of short episodes are not hashed. Past an episode's end a key is an index past the
        # keys, dropped by the scatter.
        needed = (jnp.max(mask.sum(-1)) + c - 1) // c

        def chunk(carry):
            i, out = carry
            o = jax.lax.dynamic_slice_in_dim(obs, i * c, c, axis=1)
            m = jax.lax.dynamic_slice_in_dim(mask, i * c, c, axis=1)
            keys = jnp.where(m, self.keys(state, o), self.num_keys).reshape(-1)
            return i + 1, out.at[keys].set(1.0, mode="drop")

        return jax.lax.while_loop(lambda carry: carry[0] < needed, chunk, (jnp.int32(0), out))[1]

    summary = visited

    def bonus(self, state: CountsState, visited: Array) -> Array:
        return jnp.sum(visited * jax.lax.rsqrt(1.0 + state.counts))

    def update(self, state: CountsState, rng_key: Array, visited: Array) -> CountsState:
        return state._replace(counts=state.counts + jnp.sum(visited, axis=0))


# --- random network distillation -----------------------------------------------------------------


class RNDState(NamedTuple):
    target: dict  # the fixed random network f
    params: dict  # the predictor f_hat
    opt_state: optax.OptState
    obs_mean: Array  # running observation statistics (the standardisation)
    obs_var: Array
    obs_count: Array
    error_scale: Array  # running mean of e over the training batches (B's unit)
    num_updates: Array  # int32


def _mlp(key: Array, n_in: int, hidden: int, n_out: int) -> dict:
    k1, k2 = jax.random.split(key)
    return {"W1": jax.random.normal(k1, (n_in, hidden)) * jnp.sqrt(2.0 / n_in), "b1": jnp.zeros(hidden),
            "W2": jax.random.normal(k2, (hidden, n_out)) * jnp.sqrt(1.0 / hidden), "b2": jnp.zeros(n_out)}


def _apply(params: dict, x: Array) -> Array:
    return jax.nn.relu(x @ params["W1"] + params["b1"]) @ params["W2"] + params["b2"]


@dataclass(frozen=True)
class RND:
    """Random network distillation: a ``hidden``-unit predictor of a fixed random network's
    ``features`` outputs, ``train_steps`` Adam steps of ``batch_size`` visited states per update;
    a point's bonus from at most ``bonus_rows`` of its states."""

    obs_size: int
    hidden: int = 150
    features: int = 16
    learning_rate: float = 1e-3
    train_steps: int = 1
    batch_size: int = 256
    min_var: float = 1e-2
    scale_rate: float = 0.05
    clip: float = 5.0
    bonus_rows: int = 64
    name: str = field(default="rnd", init=False)

    def __post_init__(self):
        for k in ("hidden", "features", "train_steps", "batch_size", "bonus_rows"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"rnd {k} must be an integer >= 1, got {v!r}")
        for k in ("learning_rate", "min_var", "clip"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < float("inf"):
                raise ValueError(f"rnd {k} must be a finite number > 0, got {v!r}")
        if not (isinstance(self.scale_rate, (int, float)) and 0 < self.scale_rate <= 1):
            raise ValueError(f"rnd scale_rate must be in (0, 1], got {self.scale_rate!r}")

    def optimizer(self) -> optax.GradientTransformation:
        return optax.chain(optax.adam(self.learning_rate), optax.clip_by_global_norm(1.0))

    def init(self, rng_key: Array) -> RNDState:
        k_target, k_pred = jax.random.split(rng_key)
        target = _mlp(k_target, self.obs_size, self.hidden, self.features)
        params = _mlp(k_pred, self.obs_size, self.hidden, self.features)
        d = self.obs_size
        return RNDState(target, params, self.optimizer().init(params), jnp.zeros(d), jnp.ones(d),
                        jnp.float32(0.0), jnp.float32(0.0), jnp.int32(0))

    def _standardise(self, state: RNDState, obs: Array) -> Array:
        z = (obs - state.obs_mean) / jnp.sqrt(jnp.maximum(state.obs_var, self.min_var))
        return jnp.clip(z, -self.clip, self.clip)

    def _errors(self, params: dict, state: RNDState, obs: Array) -> Array:
        x = self._standardise(state, obs)
        return jnp.mean((_apply(params, x) - jax.lax.stop_gradient(_apply(state.target, x))) ** 2, axis=-1)

    def errors(self, state: RNDState, obs: Array) -> Array:
        """e(s) for each observation ``[..., d]``."""
        return self._errors(state.params, state, obs)

    def summary(self, state: RNDState, traj: Trajectories) -> tuple[Array, Array]:
        """(states ``[M, d]``, valid ``[M]``): every s-th visited state (module docstring)."""
        obs, valid = visited_states(traj)
        stride = -(-obs.shape[-2] * int(np.prod(obs.shape[:-2])) // self.bonus_rows)  # ceil
        return obs[..., ::stride, :].reshape(-1, obs.shape[-1]), valid[..., ::stride].reshape(-1)

    def bonus(self, state: RNDState, summary: tuple[Array, Array]) -> Array:
        obs, valid = summary
        e = jnp.sum(jnp.where(valid, self.errors(state, obs), 0.0)) / jnp.maximum(jnp.sum(valid), 1)
        scale = jnp.where(state.num_updates > 0, state.error_scale, e)  # untrained: every point's B is 1
        return e / jnp.maximum(scale, 1e-8)

    def update(self, state: RNDState, rng_key: Array, summary: tuple[Array, Array]) -> RNDState:
        obs, valid = (x.reshape(-1, *x.shape[2:]) for x in summary)
        state = _update_normaliser(state, obs, valid)
        rows = _systematic_rows(rng_key, obs.shape[0], self.train_steps, self.batch_size)  # [steps, batch]
        opt = self.optimizer()

        def loss_fn(params, r):
            inside = r < obs.shape[0]  # the last stride may run past the rows
            r = jnp.minimum(r, obs.shape[0] - 1)
            w = (valid[r] & inside).astype(jnp.float32)
            return jnp.sum(w * self._errors(params, state, obs[r])) / jnp.maximum(jnp.sum(w), 1.0)

        def one(carry, r):
            params, opt_state = carry
            loss, grads = jax.value_and_grad(loss_fn)(params, r)
            updates, opt_state = opt.update(grads, opt_state, params)
            return (optax.apply_updates(params, updates), opt_state), loss

        (params, opt_state), losses = jax.lax.scan(one, (state.params, state.opt_state), rows)
        first_loss = losses[0]  # e on a fresh batch, before this update's training: B's unit
        rate = jnp.where(state.num_updates == 0, 1.0, self.scale_rate)
        scale = state.error_scale + rate * (first_loss - state.error_scale)
        ok = jnp.all(jnp.isfinite(losses)) & jnp.all(
            jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(params)]))
        keep = lambda new, old: jax.tree.map(lambda a, b: jnp.where(ok, a, b), new, old)  # noqa: E731
        return state._replace(params=keep(params, state.params), opt_state=keep(opt_state, state.opt_state),
                              error_scale=jnp.where(ok, scale, state.error_scale),
                              num_updates=state.num_updates + ok.astype(jnp.int32))


def _systematic_rows(rng_key: Array, num_rows: int, steps: int, batch: int) -> Array:
    """``[steps, batch]`` row indices, each step a systematic sample of the ``num_rows`` rows: every
    s-th row from a uniform random start, s the smallest stride leaving at most ``batch`` rows
    (every row is equally likely to be drawn; indices past the rows and invalid rows weigh 0 in
    the loss). One draw
    per step instead of ``batch`` (``randint`` and a search per row were most of an update)."""
    stride = -(-num_rows // batch)
    n = -(-num_rows // stride)
    start = jax.random.randint(rng_key, (steps, 1), 0, stride)
    return start + stride * jnp.arange(n)[None, :]


def _update_normaliser(state, obs: Array, valid: Array):
    """Chan et al.'s parallel update of the running mean and variance with the valid rows."""
    w = valid.astype(jnp.float32)[:, None]
    n_b = jnp.sum(w)
    mean_b = jnp.sum(obs * w, axis=0) / jnp.maximum(n_b, 1.0)
    var_b = jnp.sum((obs - mean_b) ** 2 * w, axis=0) / jnp.maximum(n_b, 1.0)
    n_a, n = state.obs_count, state.obs_count + n_b
    delta = mean_b - state.obs_mean
    mean = state.obs_mean + delta * n_b / jnp.maximum(n, 1.0)
    var = (state.obs_var * n_a + var_b * n_b + delta**2 * n_a * n_b / jnp.maximum(n, 1.0)) / jnp.maximum(n, 1.0)
    var = jnp.where(n_a > 0, var, var_b)
    return state._replace(obs_mean=jnp.where(n_b > 0, mean, state.obs_mean),
                          obs_var=jnp.where(n_b > 0, var, state.obs_var), obs_count=n)


# --- the paper's forward model --------------------------------------------------------------------


@dataclass(frozen=True)
class Forward:
    """The paper's next-state Phi (``curiosity.Curiosity`` settings) as a novelty estimator."""

    obs_size: int
    num_actions: int
    config: forward_net.Curiosity = forward_net.Curiosity()
    name: str = field(default="forward", init=False)

    def init(self, rng_key: Array) -> forward_net.CuriosityState:
        return forward_net.init(self.config, rng_key, self.obs_size, self.num_actions)

    def summary(self, state: forward_net.CuriosityState, traj: Trajectories) -> Trajectories:
        return traj

    def bonus(self, state: forward_net.CuriosityState, traj: Trajectories) -> Array:
        return jnp.mean(forward_net.errors(self.config, state, traj, self.num_actions))

    def update(self, state: forward_net.CuriosityState, rng_key: Array, traj: Trajectories):
        flat = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), traj)
        scored = forward_net.errors(self.config, state, flat, self.num_actions)
        state = forward_net.update_error_scale(self.config, state, scored)
        return forward_net.update(self.config, state, rng_key, flat, self.num_actions)[0]


Novelty = Counts | RND | Forward

COUNT_OPTIONS = ("bits", "bins")


def make(kind: Any, env: Environment, **options: Any) -> Novelty:
    """The estimator ``kind`` for ``env``: ``"counts"`` (the grids' cells; ``bins``: a ``BoxGrid``
    over the env's observation bounds; else SimHash with ``bits``, default 12), ``"rnd"``
    (``RND``'s options), ``"forward"`` (``curiosity.Curiosity``'s options); an estimator instance
    is returned as it is."""
    if isinstance(kind, (Counts, RND, Forward)):
        return kind
    if kind not in KINDS:
        raise ValueError(f"curiosity must be one of {KINDS} (or a Counts, RND or Forward estimator), got {kind!r}")
    try:
        if kind == "counts":
            unknown = sorted(set(options) - set(COUNT_OPTIONS))
            if unknown:
                raise TypeError(f"unexpected option(s) {unknown}; counts takes {COUNT_OPTIONS}")
            if hasattr(env, "index_from_obs") and not options:
                return Counts(env.obs_size, env.num_cells, env.index_from_obs)
            if "bins" in options:
                if "bits" in options:
                    raise TypeError("give bins (a grid over the observation box) or bits (SimHash), not both")
                low, high = tuple(getattr(env, "obs_low", ())), tuple(getattr(env, "obs_high", ()))
                if not low:
                    raise TypeError(f"bins needs an observation box with finite bounds (obs_low, obs_high); "
                                    f"{getattr(env, 'name', env)} has none: use bits (SimHash)")
                grid = BoxGrid(low, high, options["bins"])
                return Counts(env.obs_size, grid.num_keys, grid)
            bits = options.get("bits", 12)
            return Counts(env.obs_size, 2 ** bits if isinstance(bits, int) and 0 < bits <= 20 else 1, None, bits)
        if kind == "rnd":
            return RND(env.obs_size, **options)
        return Forward(env.obs_size, env.action_width, forward_net.Curiosity(**options))
    except TypeError as e:
        raise ValueError(f"bad {kind} curiosity option: {e}") from None
