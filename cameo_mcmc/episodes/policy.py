"""Softmax policies over a flat parameter vector theta (the MCMC state).

A policy is what ``rollout``, every kernel, the portfolio and ``load_policy`` use: ``obs_size``,
``num_actions``, ``num_params``, ``param_names()``, ``init(key)``, ``check_theta(theta)``,
``act(theta, obs, u)`` (the action that the uniforms ``u`` of one step pick, ``noise_shape``
of them per step, and its log-density: what ``rollout`` calls), ``log_prob``, ``sample``,
``greedy`` (the mode: what a user replays) and ``log_likelihood`` (a weighted sum of
log pi(a_t | s_t), what the likelihood-ratio gradient differentiates). The softmax over
``logits(theta, obs)`` (``SoftmaxPolicy``) is the policy over discrete actions; over a box of
actions it is ``gaussian_policy.GaussianPolicy``. Stochastic policies are required: the
trajectory bootstrap's importance weights pi_theta'(a|s) / pi_theta(a|s) need every action to
have positive probability (density).

``MLPPolicy`` is the paper's agent (Sec. V-A): one hidden layer of 8 ReLU units; theta is laid
out layer by layer as (W_1 row-major [in, out], b_1, W_2, b_2, ...). Any other JAX network
(flax, equinox, a plain function) is ``network_policy.NetworkPolicy``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import jax
import jax.numpy as jnp
import numpy as np

from ..envs.base import Array, Environment


@runtime_checkable
class Policy(Protocol):
    """What the package needs of a policy over a flat theta (module docstring).

    Attributes
    ----------
    obs_size : int
        The observation's length.
    num_actions : int
        Discrete actions (0 for a continuous policy).
    noise_shape : tuple
        The shape of the uniforms ``act`` turns into one action.
    """

    obs_size: int
    num_actions: int

    @property
    def num_params(self) -> int: ...

    def param_names(self) -> list[str]: ...

    def init(self, key: Array) -> Array: ...

    def check_theta(self, theta: Any) -> None: ...

    def describe(self) -> str: ...

    def log_prob(self, theta: Array, obs: Array, action: Array) -> Array: ...

    def sample(self, key: Array, theta: Array, obs: Array) -> Array: ...

    def greedy(self, theta: Array, obs: Array) -> Array: ...

    noise_shape: tuple

    def act(self, theta: Array, obs: Array, u: Array) -> tuple[Array, Array]: ...

    def log_likelihood(self, theta: Array, obs: Array, actions: Array, weights: Array) -> Array: ...


def check_fits(policy: Policy, env: Environment, what: str | None = None) -> None:
    """Raise ``ValueError`` unless ``policy`` acts in ``env``'s observation and action spaces."""
    what = what or f"env {env.name}"
    if getattr(env, "continuous", False) != bool(getattr(policy, "action_size", 0)):
        kind = "continuous" if env.continuous else "discrete"
        raise ValueError(f"policy ({policy.describe()}) does not fit {what}: its actions are {kind} "
                         f"({'GaussianPolicy' if env.continuous else 'MLPPolicy / NetworkPolicy'} fits it)")
    if env.continuous:
        got = (policy.obs_size, policy.action_size, tuple(policy.action_low), tuple(policy.action_high))
        want = (env.obs_size, env.action_size, tuple(env.action_low), tuple(env.action_high))
        if got != want:
            raise ValueError(f"policy (obs_size, action_size, action_low, action_high) = {got} does not fit "
                             f"{what}: {want}")
    elif policy.obs_size != env.obs_size or policy.num_actions != env.num_actions:
        raise ValueError(f"policy (obs_size={policy.obs_size}, num_actions={policy.num_actions}) does not "
                         f"fit {what} (obs_size={env.obs_size}, num_actions={env.num_actions})")


class SoftmaxPolicy:
    """pi_theta(. | obs) = softmax(logits(theta, obs)): the part every policy shares."""

    noise_shape = ()  # one uniform per step picks the action (inverse CDF)
    action_size = 0  # discrete actions

    def check_theta(self, theta: Any) -> None:
        shape = np.shape(theta)
        if not shape or shape[-1] != self.num_params:
            raise ValueError(
                f"theta must have last dimension num_params={self.num_params} "
                f"({self.describe()}), got shape {shape}"
            )

    def log_probs(self, theta: Array, obs: Array) -> Array:
        """log pi_theta(. | obs), shape ``[..., num_actions]``."""
        return jax.nn.log_softmax(self.logits(theta, obs), axis=-1)

    def log_prob(self, theta: Array, obs: Array, action: Array) -> Array:
        """log pi_theta(action | obs)."""
        lp = self.log_probs(theta, obs)
        return jnp.take_along_axis(lp, jnp.asarray(action)[..., None], axis=-1)[..., 0]

    def sample(self, key: Array, theta: Array, obs: Array) -> Array:
        """Draw actions from pi_theta(. | obs)."""
        return jax.random.categorical(key, self.logits(theta, obs), axis=-1)

    def greedy(self, theta: Array, obs: Array) -> Array:
        """The most probable action (used to read off a policy's path)."""
        return jnp.argmax(self.logits(theta, obs), axis=-1)

    def act(self, theta: Array, obs: Array, u: Array) -> tuple[Array, Array]:
        """The action that ``u`` (in [0, 1), shape ``obs.shape[:-1]``) picks by inverse CDF of
        pi_theta(. | obs), int32, and its log-probability."""
        logp_all = jax.nn.log_softmax(self.logits(theta, obs), axis=-1)
        cdf = jnp.cumsum(jnp.exp(logp_all), axis=-1)
        action = jnp.sum(u[..., None] > cdf[..., :-1], axis=-1).astype(jnp.int32)
        return action, jnp.take_along_axis(logp_all, action[..., None], axis=-1)[..., 0]

    def log_likelihood(self, theta: Array, obs: Array, actions: Array, weights: Array) -> Array:
        """sum weights * log pi_theta(actions | obs), as one weighted one-hot contraction (a
        gather's transpose is a scatter: the one-hot form is cheaper to differentiate)."""
        w = weights[..., None] * jax.nn.one_hot(actions, self.num_actions, dtype=jnp.float32)
        return jnp.sum(w * self.log_probs(theta, obs))


@dataclass(frozen=True)
class MLPPolicy(SoftmaxPolicy):
    """The paper's softmax MLP; ``models.get`` rebuilds it from a run's attributes.

    Attributes
    ----------
    obs_size : int
        Inputs.
    num_actions : int
        Outputs: the softmax's logits.
    hidden : tuple of int
        Hidden widths (tanh layers; the paper's (8,)).
    init_scale : float
        sigma_p of theta_0 ~ N(0, sigma_p^2 I).
    """

    kind = "mlp"
    obs_size: int
    num_actions: int
    hidden: tuple[int, ...] = (8,)
    init_scale: float = 1.0  # sigma_p of theta_0 ~ N(0, sigma_p^2 I)

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        if self.obs_size < 1 or self.num_actions < 1:
            raise ValueError(
                f"obs_size and num_actions (outputs) must be >= 1, got {self.obs_size}, {self.num_actions}"
            )
        if any(h < 1 for h in self.hidden):
            raise ValueError(f"hidden sizes must be >= 1, got {self.hidden}")
        if not self.init_scale > 0:
            raise ValueError(f"init_scale (sigma_p) must be > 0, got {self.init_scale}")

    @classmethod
    def for_env(
        cls, env: Environment, hidden: tuple[int, ...] = (8,), init_scale: float = 1.0
    ) -> "MLPPolicy":
        return cls(env.obs_size, env.num_actions, tuple(hidden), init_scale)

    @property
    def layer_sizes(self) -> tuple[int, ...]:
        return (self.obs_size, *self.hidden, self.num_actions)

    @property
    def num_params(self) -> int:
        s = self.layer_sizes
        return sum(a * b + b for a, b in zip(s[:-1], s[1:]))

    def param_names(self) -> list[str]:
        """A name per component of theta, e.g. ``W1[0,3]``, ``b2[1]`` (for ArviZ coords)."""
        names = []
        s = self.layer_sizes
        for k, (a, b) in enumerate(zip(s[:-1], s[1:]), start=1):
            names += [f"W{k}[{i},{j}]" for i in range(a) for j in range(b)]
            names += [f"b{k}[{j}]" for j in range(b)]
        return names

    def init(self, key: Array) -> Array:
        """theta_0 ~ N(0, init_scale^2 I), float32 of length ``num_params``."""
        return self.init_scale * jax.random.normal(key, (self.num_params,), jnp.float32)

    def describe(self) -> str:
        return f"MLP layers {self.layer_sizes}"

    def unflatten(self, theta):
        """List of (W [in, out], b [out]) from a flat theta (jax or numpy)."""
        out, i = [], 0
        s = self.layer_sizes
        for a, b in zip(s[:-1], s[1:]):
            W = theta[..., i : i + a * b].reshape(*theta.shape[:-1], a, b)
            i += a * b
            out.append((W, theta[..., i : i + b]))
            i += b
        return out

    def logits(self, theta: Array, obs: Array) -> Array:
        """Action logits for ``obs [..., obs_size]`` under one theta ``[num_params]``."""
        return _forward(self.unflatten(theta), obs, jnp)

    def numpy_logits(self, theta: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """The same forward pass in numpy (host-side rollouts, reference benchmarks)."""
        return _forward(self.unflatten(np.asarray(theta)), np.asarray(obs), np)


def _forward(layers, obs, xp):
    h = obs
    for k, (W, b) in enumerate(layers):
        h = h @ W + b
        if k < len(layers) - 1:
            h = xp.maximum(h, 0.0)
    return h
