"""Policies over a box of continuous actions: a clipped Gaussian whose mean is a network of theta.

pi_theta(. | s) draws a* = m_theta(s) + s_d z, z ~ N(0, I), and plays a = clip(a*, low, high),
the bounds of the task's action box (gymnasium clips there too: the clip in the policy makes the
task's own a no-op). The mean is m_theta(s) = c + h * f_theta(s), f the network's outputs
(``MLPPolicy``'s layout with ``action_size`` linear outputs, or any ``NetworkPolicy``), c and h
the box's centre and half-width, so one scale of theta fits every task; the standard deviation
is s_d = h * std, ``std`` relative to the half-width.

The density of the action played (what ``log_prob`` and the trajectory bootstrap's importance
weights use) is the censored Gaussian, per component, with respect to Lebesgue measure plus
point masses at the bounds: Phi((low - m) / s_d) at a = low, Phi((m - high) / s_d) at a = high,
the normal density N(a; m, s_d^2) inside. Ratios of it between two policies are the
Radon-Nikodym derivatives the bootstrap needs; the normal density at a clipped action would
not be (``tests/episodes/test_gaussian_policy.py`` plants that bug).

``std`` is fixed by default (``learn_std=False``): theta is then the behaviour alone, every
point's noise is the same (so importance weights and behaviours compare across the chain),
and the risk-seeking target E[exp(G / T)] cannot buy a better best-of-N episode with more noise.
``learn_std=True`` appends one log(std) per component to theta (clipped to [-5, 1]).
``mean_action()`` is the same policy playing its mean action (``deterministic``: a point mass,
log-density 0): what scores a policy's mean action and what the evolution strategies optimise.

Common random numbers: ``act(theta, obs, u)`` takes one uniform per component and step and
uses z = Phi^{-1}(u), so the correlated kernel's N(0, 1) noise (whose Phi is u) is the
standard normal of the actions. ``greedy`` is the mean action, clipped: what a user replays and
what the evolution-strategy peers are compared with.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import log_ndtr, ndtri

from ..envs.base import Array, Environment
from .policy import MLPPolicy

LOG_STD_RANGE = (-5.0, 1.0)  # learned log(std) (relative to the half-width) is clipped here
_HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)
_U_EPS = 2.0**-24  # u is kept in [eps, 1 - eps]: z finite


@dataclass(frozen=True)
class GaussianPolicy:
    """pi_theta(a | s): the clipped Gaussian of the module docstring. ``mean_network`` maps
    ``obs [obs_size]`` to ``[action_size]`` outputs (``logits``).

    Attributes
    ----------
    mean_network : MLPPolicy or NetworkPolicy
        Its outputs are the action's mean before the clip (``action_size`` of them).
    action_low, action_high : tuple of float
        The action box the Gaussian's draws are clipped to.
    std : float
        The Gaussian's scale (the initial one with ``learn_std``).
    learn_std : bool
        A log-std per action dimension joins theta.
    obs_low, obs_high : tuple of float
        A box the observations are scaled from to [-1, 1] before the network; () keeps them.
    deterministic : bool
        Play the mean action (scoring, the ES peers); not for the sampler.
    """

    mean_network: Any  # MLPPolicy or NetworkPolicy with action_size outputs
    action_low: tuple
    action_high: tuple
    std: float = 0.2
    learn_std: bool = False
    obs_low: tuple = ()  # a box the observations are scaled from to [-1, 1] before the network; () keeps them
    obs_high: tuple = ()
    deterministic: bool = False  # play the mean action (scoring, the ES peers); not for the sampler
    num_actions = 0  # no discrete actions
    # equal policies hash alike (compiled rollouts are cached on the policy): these are not compared
    _jit_mean: Any = field(init=False, repr=False, compare=False)
    _jit_act: Any = field(init=False, repr=False, compare=False)
    _mean_action: Any = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self):
        low, high = (tuple(float(x) for x in b) for b in (self.action_low, self.action_high))
        object.__setattr__(self, "action_low", low)
        object.__setattr__(self, "action_high", high)
        if not low or len(low) != len(high) or not all(math.isfinite(x) for x in low + high) \
                or not all(h > lo for lo, h in zip(low, high)):
            raise ValueError(f"action_low and action_high must be finite bounds with high > low, one per "
                             f"action component, got {low} and {high}")
        if getattr(self.mean_network, "num_actions", None) != len(low):
            raise ValueError(f"the mean network must have {len(low)} output(s), one per action component, got "
                             f"{getattr(self.mean_network, 'num_actions', None)} ({self.mean_network.describe()})")
        if not (isinstance(self.std, (int, float)) and 0 < self.std and math.isfinite(self.std)):
            raise ValueError(f"std (relative to the action box's half-width) must be > 0, got {self.std!r}")
        object.__setattr__(self, "obs_low", tuple(float(x) for x in self.obs_low))
        object.__setattr__(self, "obs_high", tuple(float(x) for x in self.obs_high))
        if self.obs_low and not (len(self.obs_low) == len(self.obs_high) == self.obs_size
                                 and all(h > lo for lo, h in zip(self.obs_low, self.obs_high))):
            raise ValueError(f"obs_low and obs_high must be {self.obs_size} finite bounds with high > low, got "
                             f"{self.obs_low} and {self.obs_high}")
        object.__setattr__(self, "_jit_mean", jax.jit(self.greedy))
        centre = jnp.asarray([(lo + hi) / 2 for lo, hi in zip(self.obs_low, self.obs_high)] or [0.0] * self.obs_size)
        probe = self._jit_mean(self.init(jax.random.key(0)), centre)
        if not bool(jnp.all(jnp.isfinite(probe))):
            raise ValueError(f"the mean network gives non-finite actions (NaN or inf) at its initial theta: {probe}")
        object.__setattr__(self, "_jit_act", jax.jit(lambda th, o, u: self.act(th, o, u)[0]))

    @classmethod
    def for_env(cls, env: Environment, hidden: tuple[int, ...] = (8,), init_scale: float = 1.0, *,
                std: float = 0.2, learn_std: bool = False, network: Any = None,
                scale_obs: bool = True) -> "GaussianPolicy":
        """The paper's MLP (``hidden``, theta_0 ~ N(0, init_scale^2 I)) as the mean over ``env``'s
        action box, or ``network`` (a ``NetworkPolicy`` with ``action_size`` outputs).
        ``scale_obs``: the MLP sees the observations scaled from the env's observation box
        (``obs_low`` / ``obs_high``, where it has finite ones) to [-1, 1] (MountainCar's velocity
        spans +-0.07: unscaled, only weights of ~100 would read it); a ``network`` sees them as
        they are."""
        if not env.continuous:
            raise ValueError(f"{env.name} has discrete actions: use MLPPolicy.for_env (a softmax)")
        net = network if network is not None else MLPPolicy(env.obs_size, env.action_size, tuple(hidden), init_scale)
        box = (tuple(getattr(env, "obs_low", ())), tuple(getattr(env, "obs_high", ())))
        box = box if scale_obs and network is None and box[0] else ((), ())
        return cls(net, env.action_low, env.action_high, std=std, learn_std=learn_std, obs_low=box[0],
                   obs_high=box[1])

    @property
    def kind(self) -> str:
        return "gaussian-" + str(getattr(self.mean_network, "kind", "network"))

    @property
    def obs_size(self) -> int:
        return self.mean_network.obs_size

    @property
    def action_size(self) -> int:
        return len(self.action_low)

    @property
    def noise_shape(self) -> tuple:
        return (self.action_size,)

    @property
    def num_params(self) -> int:
        return self.mean_network.num_params + (self.action_size if self.learn_std else 0)

    def param_names(self) -> list[str]:
        extra = [f"log_std[{i}]" for i in range(self.action_size)] if self.learn_std else []
        return self.mean_network.param_names() + extra

    def init(self, key: Array) -> Array:
        """theta_0: the mean network's, then log(std) per component where it is learned."""
        theta = self.mean_network.init(key)
        if self.learn_std:
            theta = jnp.concatenate([theta, jnp.full((self.action_size,), math.log(self.std), jnp.float32)])
        return theta

    def check_theta(self, theta: Any) -> None:
        shape = np.shape(theta)
        if not shape or shape[-1] != self.num_params:
            raise ValueError(f"theta must have last dimension num_params={self.num_params} "
                             f"({self.describe()}), got shape {shape}")

    def describe(self) -> str:
        noise = "learned std" if self.learn_std else f"std {self.std:g} x half-width"
        scaled = ", observations scaled to [-1, 1]" if self.obs_low else ""
        if self.deterministic:
            noise = "its mean action"
        return f"clipped Gaussian over {self.action_size} action(s), mean {self.mean_network.describe()}, {noise}{scaled}"

    def _box(self):
        low, high = jnp.asarray(self.action_low, jnp.float32), jnp.asarray(self.action_high, jnp.float32)
        return low, high, (high + low) / 2, (high - low) / 2

    def mean_and_std(self, theta: Array, obs: Array) -> tuple[Array, Array]:
        """m_theta(obs) and s_d, ``[..., action_size]`` each."""
        _, _, centre, half = self._box()
        n = self.mean_network.num_params
        if self.obs_low:
            lo, hi = jnp.asarray(self.obs_low, jnp.float32), jnp.asarray(self.obs_high, jnp.float32)
            obs = (obs - (hi + lo) / 2) / ((hi - lo) / 2)
        out = self.mean_network.logits(theta[:n], obs)
        if self.learn_std:
            log_std = jnp.clip(theta[n:], *LOG_STD_RANGE)
        else:
            log_std = jnp.full((self.action_size,), math.log(self.std), jnp.float32)
        mean = centre + half * out
        return mean, jnp.broadcast_to(half * jnp.exp(log_std), mean.shape)

    def log_prob(self, theta: Array, obs: Array, action: Array) -> Array:
        """log pi_theta(action | obs) of a played (clipped) action, summed over components."""
        low, high, _, _ = self._box()
        mean, sd = self.mean_and_std(theta, obs)
        a = jnp.asarray(action, jnp.float32)
        z = (a - mean) / sd
        inside = -0.5 * z**2 - jnp.log(sd) - _HALF_LOG_2PI
        lp = jnp.where(a <= low, log_ndtr((low - mean) / sd), jnp.where(a >= high, log_ndtr((mean - high) / sd), inside))
        return jnp.sum(lp, axis=-1)

    def act(self, theta: Array, obs: Array, u: Array) -> tuple[Array, Array]:
        """The action that the uniforms ``u [..., action_size]`` pick (z = Phi^{-1}(u)), clipped
        to the box, and its log-density."""
        low, high, _, _ = self._box()
        mean, sd = self.mean_and_std(theta, obs)
        z = ndtri(jnp.clip(jnp.asarray(u, jnp.float32), _U_EPS, 1.0 - _U_EPS))
        if self.deterministic:
            return jnp.clip(mean, low, high), jnp.zeros(mean.shape[:-1], jnp.float32)
        action = jnp.clip(mean + sd * z, low, high)
        return action, self.log_prob(theta, obs, action)

    def mean_action(self) -> "GaussianPolicy":
        """This policy playing its mean action (same theta; module docstring), one object per
        policy (what keeps its compiled rollouts cached)."""
        if self.deterministic:
            return self
        if self._mean_action is None:
            object.__setattr__(self, "_mean_action", dataclasses.replace(self, deterministic=True))
        return self._mean_action

    def sample(self, key: Array, theta: Array, obs: Array) -> Array:
        u = jax.random.uniform(key, (*jnp.shape(obs)[:-1], self.action_size))
        return self.act(theta, obs, u)[0]

    def greedy(self, theta: Array, obs: Array) -> Array:
        """The mean action, clipped to the box."""
        low, high, _, _ = self._box()
        return jnp.clip(self.mean_and_std(theta, obs)[0], low, high)

    def log_likelihood(self, theta: Array, obs: Array, actions: Array, weights: Array) -> Array:
        """sum weights * log pi_theta(actions | obs) (``weights`` shaped like ``obs[..., 0]``)."""
        return jnp.sum(weights * self.log_prob(theta, obs, actions))

    def numpy_act(self, theta: np.ndarray, obs: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """On the host (gymnasium play): the mean action, or the one ``u [action_size]`` picks."""
        theta, obs = np.asarray(theta, np.float32), np.asarray(obs, np.float32)
        if u is None:
            return np.asarray(self._jit_mean(theta, obs), np.float32)
        return np.asarray(self._jit_act(theta, obs, np.asarray(u, np.float32)), np.float32)



def default_policy(env: Environment, hidden: tuple[int, ...] = (8,), init_scale: float = 1.0, **options: Any):
    """The paper's MLP for ``env``: a softmax over discrete actions (``MLPPolicy``), the clipped
    Gaussian over a box of actions (``GaussianPolicy``, ``options`` its own)."""
    if env.continuous:
        return GaussianPolicy.for_env(env, hidden, init_scale, **options)
    if options:
        raise ValueError(f"{', '.join(sorted(options))}: options of a Gaussian policy, and {env.name}'s actions are discrete")
    return MLPPolicy.for_env(env, hidden, init_scale)
