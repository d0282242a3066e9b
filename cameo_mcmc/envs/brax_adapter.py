"""Any Brax environment as one of ours, inside the compiled program (the optional extra
``cameo-mcmc[brax]``).

Brax (Freeman et al. 2021) environments are pure functions ``reset(rng) -> State`` and
``step(state, action) -> State`` (``brax.envs.get_environment(name)``, no wrapper: no
automatic reset, no episode length). The adapter keeps Brax's ``State`` and a step counter as
its state, reads ``done`` as ``terminated`` (the task ended it: a hopper that fell), and
truncates at ``max_steps`` (Brax's training wrapper's ``episode_length``, 1000 by default).
Actions are Brax's: ``action_size`` reals in [-1, 1] (each task scales them to its actuators'
ranges; the Gaussian policy clips to the box). The step uses no key (Brax's dynamics are
deterministic); only the reset draws.

``brax_env("inverted_pendulum", backend="positional")`` builds one (keywords go to
``get_environment``); ``BraxEnv.wrap(env)`` takes a Brax environment object of one's own.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import jax.numpy as jnp

from .base import Array, Environment

BRAX_PREFIX = "brax:"


class BraxState(NamedTuple):
    brax: Any  # brax.envs.State
    time: Array  # int32, steps taken so far


@dataclass(frozen=True, eq=False)
class BraxEnv(Environment):
    """A Brax environment (``BraxEnv.wrap``)."""

    env: Any
    name: str = "brax"
    obs_size: int = 0
    num_actions: int = 0
    max_steps: int = 1000
    action_low: tuple = ()
    action_high: tuple = ()
    stochastic: ClassVar[bool] = False

    @classmethod
    def wrap(cls, env: Any, name: str | None = None, max_steps: int = 1000) -> "BraxEnv":
        missing = [a for a in ("reset", "step") if not callable(getattr(env, a, None))]
        if missing or not hasattr(env, "action_size") or not hasattr(env, "observation_size"):
            raise ValueError(f"env must have Brax's API (reset, step, action_size, observation_size); "
                             f"{type(env).__name__} lacks some")
        if not isinstance(max_steps, int) or max_steps < 1:
            raise ValueError(f"max_steps (the episode length) must be an integer >= 1, got {max_steps!r}")
        obs_size = env.observation_size
        if not isinstance(obs_size, int):
            raise ValueError(f"the observation must be one flat vector, got observation_size {obs_size!r}")
        a = int(env.action_size)
        return cls(env, name or type(env).__name__, int(obs_size), 0, max_steps, (-1.0,) * a, (1.0,) * a)

    def reset(self, key: Array):
        s = self.env.reset(key)
        return jnp.asarray(s.obs, jnp.float32), BraxState(s, jnp.zeros((), jnp.int32))

    def step(self, key: Array, state: BraxState, action: Array):
        self.check_action(action)
        s = self.env.step(state.brax, jnp.asarray(action, jnp.float32))
        time = state.time + 1
        terminated = jnp.asarray(s.done) > 0.5
        return (jnp.asarray(s.obs, jnp.float32), BraxState(s, time), jnp.asarray(s.reward, jnp.float32),
                terminated, self._truncated(time) & ~terminated)

    def observe(self, state: BraxState) -> Array:
        return jnp.asarray(state.brax.obs, jnp.float32)


def brax_env(name: str, max_steps: int = 1000, **kwargs: Any) -> BraxEnv:
    """``brax.envs.get_environment(name, **kwargs)`` as our environment (e.g. ``backend=``)."""
    try:
        from brax import envs as brax_envs
    except ImportError:
        raise ValueError("Brax environments need the optional extra: pip install 'cameo-mcmc[brax]'") from None
    known = sorted(brax_envs._envs) if hasattr(brax_envs, "_envs") else []
    if known and name not in known:
        raise ValueError(f"unknown Brax environment {name!r}; Brax has {', '.join(known)}")
    try:
        env = brax_envs.get_environment(name, **kwargs)
    except TypeError as e:
        raise ValueError(f"bad keyword for Brax {name}: {e}") from None
    return BraxEnv.wrap(env, BRAX_PREFIX + name, max_steps)
