"""Run any gymnasium environment (one without a JAX port) through the rollout interface.

The episodes run on the host, in gymnasium itself, inside a ``jax.pure_callback``: slow
(a Python loop per step) but correct, and callable from jitted and vmapped code, so a
user's own gymnasium environment can be sampled with the same kernels. Randomness stays
explicit: the callback receives reset seeds and the uniforms that choose the actions, both
drawn from the rollout's key, so the same key gives the same episodes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from .base import Environment

_CACHE: dict[tuple, gym.Env] = {}


def _discrete_size(space: gym.Space, what: str, env_id: str) -> int:
    if not isinstance(space, gym.spaces.Discrete):
        raise ValueError(f"{what} of {env_id} must be Discrete for a softmax policy, got {space}")
    return int(space.n)


@dataclass(frozen=True)
class GymnasiumEnv(Environment):
    """A gymnasium id run on the host. ``max_steps`` defaults to the id's TimeLimit."""

    env_id: str
    max_steps: int = 0
    make_kwargs: tuple[tuple[str, Any], ...] = ()
    obs_size: int = field(init=False, default=0)
    num_actions: int = field(init=False, default=0)
    name = "gymnasium"
    stochastic = True
    host = True

    def __post_init__(self):
        env = self._env()
        obs_space = env.observation_space
        if isinstance(obs_space, gym.spaces.Discrete):
            obs_size = int(obs_space.n)
        elif isinstance(obs_space, gym.spaces.Box):
            obs_size = int(np.prod(obs_space.shape))
        else:
            raise ValueError(
                f"observation space of {self.env_id} must be Box or Discrete, got {obs_space}"
            )
        object.__setattr__(self, "obs_size", obs_size)
        object.__setattr__(
            self, "num_actions", _discrete_size(env.action_space, "action space", self.env_id)
        )
        if self.max_steps <= 0:
            limit = env.spec.max_episode_steps if env.spec is not None else None
            if not limit:
                raise ValueError(
                    f"max_steps must be >= 1: {self.env_id} has no TimeLimit, pass max_steps"
                )
            object.__setattr__(self, "max_steps", int(limit))

    def _env(self) -> gym.Env:
        key = (self.env_id, self.make_kwargs)
        if key not in _CACHE:
            try:
                _CACHE[key] = gym.make(self.env_id, **dict(self.make_kwargs))
            except gym.error.Error as e:
                raise ValueError(f"unknown gymnasium id {self.env_id!r}: {e}") from None
        return _CACHE[key]

    def _obs(self, obs) -> np.ndarray:
        if isinstance(self._env().observation_space, gym.spaces.Discrete):
            out = np.zeros(self.obs_size, np.float32)
            out[int(obs)] = 1.0
            return out
        return np.asarray(obs, np.float32).reshape(-1)

    def run_episodes(self, logits_fn, theta: np.ndarray, seeds: np.ndarray, uniforms: np.ndarray):
        """Host side: ``len(seeds)`` episodes, actions by inverse CDF of ``uniforms[e, t]``."""
        env = self._env()
        E, H = uniforms.shape
        obs_buf = np.zeros((E, H, self.obs_size), np.float32)
        final_obs = np.zeros((E, self.obs_size), np.float32)
        actions = np.zeros((E, H), np.int32)
        rewards = np.zeros((E, H), np.float32)
        log_probs = np.zeros((E, H), np.float32)
        mask = np.zeros((E, H), bool)
        terminated = np.zeros(E, bool)
        truncated = np.zeros(E, bool)
        for e in range(E):
            obs, _ = env.reset(seed=int(seeds[e]))
            obs = self._obs(obs)
            for t in range(H):
                obs_buf[e, t] = obs
                logits = np.asarray(logits_fn(theta, obs), np.float64)
                logp = logits - logits.max()
                logp = logp - np.log(np.exp(logp).sum())
                cdf = np.cumsum(np.exp(logp))
                a = int(min(np.sum(uniforms[e, t] > cdf[:-1]), self.num_actions - 1))
                obs, r, term, trunc, _ = env.step(a)
                obs = self._obs(obs)
                actions[e, t], rewards[e, t], log_probs[e, t], mask[e, t] = a, r, logp[a], True
                if term or trunc or t == H - 1:
                    terminated[e] = bool(term)
                    truncated[e] = bool(trunc) or (t == H - 1 and not term)
                    obs_buf[e, t + 1 :] = obs
                    break
            final_obs[e] = obs
        return obs_buf, actions, rewards, log_probs, mask, terminated, truncated, final_obs
