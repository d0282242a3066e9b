"""The curiosity network Phi (paper Sec. IV-C): a next-state predictor whose error is a reward.

Phi is an MLP with one hidden layer of 150 ReLU units mapping the normalised observation
s_t (option: s_t and the one-hot action a_t) to a prediction of the normalised s_{t+1}. The
intrinsic term of a trajectory is its mean squared prediction error over the valid steps,

    L(tau) = (1 / |tau|) sum_t mean_d (Phi(s_t)_d - s_{t+1, d})^2,

so a policy that behaves as recent ones did is predicted well (small L), and one that does
something new is not (large L). ``aggregation`` says how the per-step errors e_t make L:
``"mean"`` (the paper's reading above), ``"sum"`` (sum_t e_t: a long novel episode counts
more than a one-step one), or ``"standardised"`` (the per-step mean as a z-score,
(L - m) / s, with m and s a running mean and sd of the L of the episodes scored so far:
an exponential moving average with rate ``scale_rate``; L then has a unit of its own,
so a weight on it does not depend on the observation scale). The sd is floored at
``scale_floor`` times the running mean: on a plateau where every episode is the same the
spread goes to zero, and an unfloored z-score would make any novelty worth any return.

Phi is trained along the chain with optax (Adam by default)
for ``train_steps`` minibatch steps per MH step, and its parameters, optimiser state and
observation normaliser (running mean and variance, Chan et al.'s parallel update) are a
pytree in the kernel state.

Phi's updates are bounded: Adam's step is clipped to a global norm of ``max_update_norm``
(1.0; Adam's steps at the default learning rate are ~0.04, so it only binds when training
diverges). A non-finite loss or update is not applied: Phi keeps its last finite
parameters and the update reports ``nonfinite``. An L that is non-finite or larger than
``max_error`` in magnitude is handled by the kernel (``cameo``): that step is scored
without curiosity, Phi is reset to a fresh network, and the event is counted
(``curiosity_reset``) and warned about once by ``sample``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from ..envs.base import Array
from .chunked import masked_time_mean
from .rollout import Trajectories

INPUTS = ("state", "state_action")
TRAIN_ON = ("proposal", "accepted")
AGGREGATIONS = ("mean", "sum", "standardised")


@dataclass(frozen=True)
class Curiosity:
    """Phi's settings. ``train_on="proposal"`` is the paper's (Algorithm 2 trains on the
    proposal's trajectories); ``"accepted"`` trains on the trajectories of the point the
    chain moves to. ``normalise`` standardises observations with running statistics (the
    variance floored at ``min_var`` so a rarely seen one-hot cell cannot explode).

    Attributes
    ----------
    hidden : int
        Phi's hidden width (the paper's 150).
    inputs : str
        What Phi reads: ``"state"`` (s_t -> s_t+1) or ``"state_action"``.
    learning_rate : float
        Adam's step size.
    train_steps : int
        Gradient steps per MH step.
    batch_size : int
        Transitions per gradient step.
    train_on : str
        ``"proposal"`` (the paper's) or ``"accepted"``.
    normalise : bool
        Standardise observations with running statistics.
    min_var : float
        The running variance's floor.
    aggregation : str
        How a trajectory's per-step errors make L: ``"mean"`` (the paper's per-step mean), ``"sum"`` or ``"standardised"``.
    scale_rate, scale_floor : float
        The running scale L is standardised by: its update rate in (0, 1] and its floor.
    max_update_norm : float
        Gradient-norm clip of a training step.
    max_error : float
        An L beyond it (or non-finite) resets Phi (``curiosity_reset`` in the info).
    """

    hidden: int = 150
    inputs: str = "state"
    learning_rate: float = 1e-3
    train_steps: int = 5
    batch_size: int = 256
    train_on: str = "proposal"
    normalise: bool = True
    min_var: float = 1e-2
    aggregation: str = "mean"
    scale_rate: float = 0.05
    scale_floor: float = 0.1
    max_update_norm: float = 1.0
    max_error: float = 1e6

    def __post_init__(self):
        if self.aggregation not in AGGREGATIONS:
            raise ValueError(f"curiosity aggregation must be one of {AGGREGATIONS}, got {self.aggregation!r}")
        if not (isinstance(self.scale_rate, (int, float)) and 0 < self.scale_rate <= 1):
            raise ValueError(f"curiosity scale_rate must be in (0, 1], got {self.scale_rate!r}")
        if not (isinstance(self.scale_floor, (int, float)) and self.scale_floor >= 0):
            raise ValueError(f"curiosity scale_floor must be >= 0, got {self.scale_floor!r}")
        if self.inputs not in INPUTS:
            raise ValueError(f"curiosity inputs must be one of {INPUTS}, got {self.inputs!r}")
        if self.train_on not in TRAIN_ON:
            raise ValueError(f"curiosity train_on must be one of {TRAIN_ON}, got {self.train_on!r}")
        if not (isinstance(self.learning_rate, (int, float)) and self.learning_rate > 0):
            raise ValueError(f"curiosity learning_rate must be > 0, got {self.learning_rate!r}")
        for name in ("hidden", "train_steps", "batch_size"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < (0 if name == "train_steps" else 1):
                raise ValueError(f"curiosity {name} must be an integer >= {0 if name == 'train_steps' else 1}, got {v!r}")
        for name in ("max_update_norm", "max_error"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < float("inf"):
                raise ValueError(f"curiosity {name} must be a finite number > 0, got {v!r}")
        if not self.min_var > 0:
            raise ValueError(f"curiosity min_var must be > 0, got {self.min_var!r}")

    def optimizer(self) -> optax.GradientTransformation:
        return optax.chain(optax.adam(self.learning_rate), optax.clip_by_global_norm(self.max_update_norm))


class CuriosityState(NamedTuple):
    params: dict  # Phi's weights {"W1", "b1", "W2", "b2"}
    opt_state: optax.OptState
    obs_mean: Array  # running statistics of the observations (normaliser)
    obs_var: Array
    obs_count: Array
    num_updates: Array  # int32, minibatch steps applied
    error_mean: Array  # running mean and variance of per-episode L ("standardised")
    error_var: Array
    error_count: Array  # float32, steps that fed error_mean/error_var


class CuriosityUpdate(NamedTuple):
    loss: Array  # mean training loss of the applied steps (NaN if none)
    nonfinite: Array  # bool: some step had a non-finite loss or update and was skipped


def init(config: Curiosity, key: Array, obs_size: int, num_actions: int) -> CuriosityState:
    """He-initialised Phi, fresh Adam state, an empty normaliser."""
    n_in = obs_size + (num_actions if config.inputs == "state_action" else 0)
    k1, k2 = jax.random.split(key)
    params = {
        "W1": jax.random.normal(k1, (n_in, config.hidden)) * jnp.sqrt(2.0 / n_in),
        "b1": jnp.zeros(config.hidden),
        "W2": jax.random.normal(k2, (config.hidden, obs_size)) * jnp.sqrt(1.0 / config.hidden),
        "b2": jnp.zeros(obs_size),
    }
    return CuriosityState(
        params, config.optimizer().init(params), jnp.zeros(obs_size), jnp.ones(obs_size),
        jnp.float32(0.0), jnp.int32(0), jnp.float32(0.0), jnp.float32(1.0), jnp.float32(0.0),
    )


def _normalise(config: Curiosity, state: CuriosityState, obs: Array) -> Array:
    if not config.normalise:
        return obs
    return (obs - state.obs_mean) / jnp.sqrt(jnp.maximum(state.obs_var, config.min_var))


def _predict(config: Curiosity, params: dict, state: CuriosityState, obs: Array, actions: Array,
             num_actions: int) -> Array:
    x = _normalise(config, state, obs)
    if config.inputs == "state_action":  # discrete actions one-hot, continuous ones as they are
        a = actions if jnp.issubdtype(actions.dtype, jnp.floating) else jax.nn.one_hot(actions, num_actions)
        x = jnp.concatenate([x, a], axis=-1)
    h = jax.nn.relu(x @ params["W1"] + params["b1"])
    return h @ params["W2"] + params["b2"]


def step_errors(config, params, state, obs, actions, next_obs, num_actions):
    """Phi's squared prediction error of each transition ``obs [..., d] -> next_obs``, ``[...]``."""
    pred = _predict(config, params, state, obs, actions, num_actions)
    return jnp.mean((pred - _normalise(config, state, next_obs)) ** 2, axis=-1)


def errors(config: Curiosity, state: CuriosityState, traj: Trajectories, num_actions: int) -> Array:
    """L(tau) for each episode, ``[E]``: mean squared prediction error over valid steps.

    Computed in time chunks that skip padding (``chunked.masked_time_mean``)."""

    def fn(st, obs, actions, next_obs):
        return step_errors(config, st.params, st, obs, actions, next_obs, num_actions)

    # Chunks of at most 320 transitions over the whole batch (chains x episodes x steps) keep
    # the hidden activations (320 x 150 floats) in cache; the chunk size is the fastest one
    # ``benchmarks/studies/curiosity_errors.py`` measures (docs/benchmarks.md). Chunking also skips
    # the padding after short episodes.
    per_step = masked_time_mean(fn, state, (traj.obs, traj.actions, traj.next_obs()), traj.mask,
                                chunk=traj.mask.shape[-1], max_rows=320)
    if config.aggregation == "sum":
        return per_step * traj.lengths.astype(per_step.dtype)
    if config.aggregation == "standardised":
        return (per_step - state.error_mean) / _error_sd(config, state)
    return per_step


def _error_sd(config: Curiosity, state: CuriosityState) -> Array:
    """The running sd of L, floored at ``scale_floor`` x |running mean| (and 1e-6)."""
    floor = jnp.maximum(config.scale_floor * jnp.abs(state.error_mean), 1e-6)
    return jnp.maximum(jnp.sqrt(jnp.maximum(state.error_var, 0.0)), floor)


def update_error_scale(config: Curiosity, state: CuriosityState, standardised: Array,
                       enabled: Array | bool = True) -> CuriosityState:
    """Fold the episodes' L into the running mean/sd used by ``"standardised"``.

    Takes the *standardised* errors just computed (so no second pass through Phi) and
    undoes the standardisation; the first call sets the scale from its batch, later
    ones move it by ``scale_rate`` (an EMA: the scale adapts along the chain, as Phi does)."""
    if config.aggregation != "standardised":
        return state
    raw = standardised * _error_sd(config, state) + state.error_mean
    ok = jnp.all(jnp.isfinite(raw)) & jnp.asarray(enabled)
    m_b, v_b = jnp.mean(raw), jnp.var(raw)
    first = state.error_count == 0
    rate = jnp.where(first, 1.0, config.scale_rate)
    delta = m_b - state.error_mean
    mean = state.error_mean + rate * delta
    var = (1 - rate) * (state.error_var + rate * delta**2) + rate * v_b
    var = jnp.where(first, jnp.maximum(v_b, 1e-12), var)
    return state._replace(
        error_mean=jnp.where(ok, mean, state.error_mean),
        error_var=jnp.where(ok, var, state.error_var),
        error_count=state.error_count + ok.astype(jnp.float32),
    )


def _update_normaliser(state: CuriosityState, obs: Array, mask: Array) -> CuriosityState:
    w = mask.astype(jnp.float32)[..., None]
    n_b = jnp.sum(w)
    mean_b = jnp.sum(obs * w, axis=(0, 1)) / jnp.maximum(n_b, 1.0)
    var_b = jnp.sum(((obs - mean_b) ** 2) * w, axis=(0, 1)) / jnp.maximum(n_b, 1.0)
    n_a = state.obs_count
    n = n_a + n_b
    delta = mean_b - state.obs_mean
    mean = state.obs_mean + delta * n_b / jnp.maximum(n, 1.0)
    m2 = state.obs_var * n_a + var_b * n_b + delta**2 * n_a * n_b / jnp.maximum(n, 1.0)
    var = jnp.where(n_a > 0, m2 / jnp.maximum(n, 1.0), var_b)
    keep = n_b == 0
    return state._replace(
        obs_mean=jnp.where(keep, state.obs_mean, mean),
        obs_var=jnp.where(keep, state.obs_var, jnp.where(n_a > 0, var, var_b)),
        obs_count=n,
    )


def update(
    config: Curiosity, state: CuriosityState, key: Array, traj: Trajectories, num_actions: int,
    enabled: Array | bool = True,
) -> tuple[CuriosityState, CuriosityUpdate]:
    """Train Phi on ``traj``'s valid transitions: ``train_steps`` Adam steps on minibatches
    drawn uniformly among them. ``enabled=False`` (e.g. after ``freeze_after``) leaves the
    state untouched. Steps with a non-finite loss or update are skipped and reported."""
    enabled = jnp.asarray(enabled) & (traj.mask.sum() > 0)
    obs = traj.obs.reshape(-1, traj.obs.shape[-1])
    next_obs = traj.next_obs().reshape(-1, traj.obs.shape[-1])
    actions = traj.actions.reshape(-1, *traj.actions.shape[traj.mask.ndim:])
    # Uniform draws among the valid transitions by inverse CDF on the mask's running count
    # (O(batch log n), where jax.random.categorical over all N*T slots is O(batch N T)).
    counts = jnp.cumsum(traj.mask.reshape(-1).astype(jnp.int32))
    normed = _update_normaliser(state, traj.obs, traj.mask)
    base = jax.tree.map(lambda new, old: jnp.where(enabled, new, old), normed, state)
    opt = config.optimizer()

    # Every step's minibatch drawn and gathered up front: the same draws as one per step, with
    # fewer ops inside the loop of Adam steps.
    keys = jax.random.split(key, config.train_steps)
    u = jax.vmap(lambda k: jax.random.randint(k, (config.batch_size,), 0, jnp.maximum(counts[-1], 1)))(keys)
    idx = jnp.searchsorted(counts, u, side="right")  # [train_steps, batch_size]
    minibatches = (obs[idx], actions[idx], next_obs[idx])

    def loss_fn(params, batch):
        return jnp.mean(step_errors(config, params, base, *batch, num_actions))

    def one(carry, batch):
        params, opt_state, bad, total = carry
        loss, grads = jax.value_and_grad(loss_fn)(params, batch)
        updates, new_opt = opt.update(grads, opt_state, params)
        new_params = optax.apply_updates(params, updates)
        finite = jnp.isfinite(loss) & jnp.all(
            jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(new_params)]))
        ok = finite & enabled
        pick = lambda a, b: jax.tree.map(lambda x, y: jnp.where(ok, x, y), a, b)  # noqa: E731
        return (pick(new_params, params), pick(new_opt, opt_state), bad | (enabled & ~finite),
                total + jnp.where(ok, loss, 0.0)), ok

    (params, opt_state, bad, total), oks = jax.lax.scan(
        one, (base.params, base.opt_state, jnp.bool_(False), jnp.float32(0.0)), minibatches)
    n_ok = jnp.sum(oks)
    new_state = base._replace(params=params, opt_state=opt_state,
                              num_updates=base.num_updates + n_ok.astype(jnp.int32))
    loss = jnp.where(n_ok > 0, total / jnp.maximum(n_ok, 1), jnp.nan)
    return new_state, CuriosityUpdate(loss, bad)
