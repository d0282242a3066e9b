"""Any environment with gymnax's API as one of ours, inside the compiled program.

gymnax (Lange 2022) environments are pure functions ``reset_env(key, params)`` and
``step_env(key, state, action, params)`` with their parameters as data, as ours are. gymnax's
public ``step`` resets automatically when an episode ends; the adapter calls ``step_env`` and
``reset_env`` instead, so an episode ends where ours do and ``rollout`` masks what follows
(docs/design.md §2). ``done`` from ``step_env`` is split into ``terminated`` (the task ended
it) and ``truncated`` (the new state's ``time`` reached ``params.max_steps_in_episode``, the
horizon, ``max_steps``). Observations are flattened to float32 vectors. The action space is
discrete (``num_actions``) or a box with finite bounds (``action_low`` / ``action_high``,
flattened: a continuous action is a float32 vector ``[action_size]``, reshaped to the space's
shape for ``step_env``). ``obs_low`` / ``obs_high`` are the observation space's bounds (flattened; empty
where it has none), which a count-based novelty can grid (``novelty.make("counts", bins=)``).

``gymnax_env("MountainCar-v0")`` builds one with ``gymnax.make`` (the optional extra
``cameo-mcmc[gymnax]``); ``GymnaxEnv.wrap(env, params)`` takes a user's own object with the
same API.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

import jax.numpy as jnp
import numpy as np

from .base import Array, Environment

GYMNAX_PREFIX = "gymnax:"
API = ("reset_env", "step_env", "observation_space", "action_space")


# gymnax's tasks whose observations are laid out as gymnasium's (what ``kind`` draws)
GYMNAX_KINDS = {"CartPole-v1": "cart-pole", "Acrobot-v1": "acrobot", "Pendulum-v1": "pendulum",
                "MountainCar-v0": "mountain-car", "MountainCarContinuous-v0": "mountain-car"}


@dataclass(frozen=True, eq=False)
class GymnaxEnv(Environment):
    """A gymnax environment and its parameters (``GymnaxEnv.wrap``)."""

    env: Any
    params: Any
    name: str = "gymnax"
    obs_size: int = 0
    num_actions: int = 0
    max_steps: int = 0
    obs_shape: tuple = field(default=())
    obs_low: tuple = field(default=())
    obs_high: tuple = field(default=())
    action_low: tuple = field(default=())
    action_high: tuple = field(default=())
    action_shape: tuple = field(default=())
    stochastic: ClassVar[bool] = True  # gymnax steps may use their key: rollouts give each its own

    @classmethod
    def wrap(cls, env: Any, params: Any = None, name: str | None = None) -> "GymnaxEnv":
        """``env`` (gymnax's API, ``API``) with ``params`` (default ``env.default_params``)."""
        missing = [a for a in API if not callable(getattr(env, a, None))]
        if missing:
            raise ValueError(f"env must have gymnax's API ({', '.join(API)}); {type(env).__name__} lacks "
                             f"{', '.join(missing)}")
        params = env.default_params if params is None else params
        space = env.action_space(params)
        n, a_low, a_high, a_shape = _action_space(space)
        obs_space = env.observation_space(params)
        shape = tuple(int(d) for d in obs_space.shape)
        horizon = getattr(params, "max_steps_in_episode", None)
        if not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise ValueError("params.max_steps_in_episode (the horizon) must be an integer >= 1")
        low, high = _bounds(obs_space, shape)
        return cls(env, params, name or getattr(env, "name", type(env).__name__), int(np.prod(shape) or 1),
                   int(n), int(horizon), shape, low, high, a_low, a_high, a_shape)

    @property
    def kind(self) -> str:
        """The behaviour figures' drawing (``Environment.kind``): gymnax's classic-control tasks
        keep gymnasium's observation layouts; any other is "generic"."""
        return GYMNAX_KINDS.get(self.name, "generic")

    def _obs(self, obs: Array) -> Array:
        return jnp.asarray(obs, jnp.float32).reshape(self.obs_size)

    def reset(self, key: Array):
        obs, state = self.env.reset_env(key, self.params)
        return self._obs(obs), state

    def step(self, key: Array, state: Any, action: Array):
        self.check_action(action)
        if self.continuous:
            action = jnp.asarray(action, jnp.float32).reshape(self.action_shape)
        else:
            action = jnp.asarray(action, jnp.int32)
        obs, new_state, reward, done, _ = self.env.step_env(key, state, action, self.params)
        truncated = jnp.asarray(new_state.time) >= self.max_steps
        done = jnp.asarray(done, bool)
        return self._obs(obs), new_state, jnp.asarray(reward, jnp.float32), done & ~truncated, truncated

    def observe(self, state: Any) -> Array:
        return self._obs(self.env.get_obs(state, self.params))


def _describe(space: Any) -> str:
    attrs = {k: getattr(space, k) for k in ("n", "low", "high", "shape") if hasattr(space, k)}
    return f"{type(space).__name__}({', '.join(f'{k}={np.asarray(v).tolist()!r}' for k, v in attrs.items())})"


def _action_space(space: Any) -> tuple[int, tuple, tuple, tuple]:
    """(num_actions, low, high, shape) of a discrete space (n >= 2) or a box with finite bounds."""
    n = getattr(space, "n", None)
    if n is not None:
        if not isinstance(n, (int, np.integer)) or n < 2:
            raise ValueError(f"a discrete action space needs >= 2 actions, got {_describe(space)}")
        return int(n), (), (), ()
    shape = tuple(int(d) for d in getattr(space, "shape", ()) or ())
    low, high = _bounds(space, shape or (1,))
    if not low:
        raise ValueError(f"the action space must be discrete (n) or a box with finite bounds, high > low (the "
                         f"policy's actions are clipped to them), got {_describe(space)}")
    return 0, low, high, shape


def _bounds(space: Any, shape: tuple) -> tuple[tuple, tuple]:
    """The observation box's bounds, flattened, or ``((), ())`` where they are not finite."""
    try:
        low = np.broadcast_to(np.asarray(space.low, np.float64), shape).ravel()
        high = np.broadcast_to(np.asarray(space.high, np.float64), shape).ravel()
    except (AttributeError, ValueError, TypeError):
        return (), ()
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(high > low)):
        return (), ()
    return tuple(map(float, low)), tuple(map(float, high))


def gymnax_env(name: str, **params: Any) -> GymnaxEnv:
    """``gymnax.make(name)`` as our environment; ``params`` replace fields of its default
    parameters (e.g. ``max_steps_in_episode=200``), and any other keyword goes to the
    environment's constructor (e.g. DeepSea's ``size=10``)."""
    try:
        import gymnax
    except ImportError:
        raise ValueError("gymnax environments need the optional extra: pip install 'cameo-mcmc[gymnax]'") from None
    if name not in gymnax.registered_envs:
        raise ValueError(f"unknown gymnax environment {name!r}; gymnax has {', '.join(gymnax.registered_envs)}")
    env, default = gymnax.make(name)
    fields = {f.name for f in dataclasses.fields(default)}
    env_kwargs = {k: v for k, v in params.items() if k not in fields}
    params = {k: v for k, v in params.items() if k in fields}
    try:
        if env_kwargs:  # the constructor's own keywords (DeepSea's size)
            env, default = gymnax.make(name, **env_kwargs)
        chosen = default.replace(**params) if params else default
    except (TypeError, ValueError) as e:
        raise ValueError(f"bad parameter for gymnax {name} (its parameters: {', '.join(sorted(fields))}; "
                         f"other keywords go to its constructor): {e}") from None
    return GymnaxEnv.wrap(env, chosen, name)
