"""Any JAX network as a policy over a flat theta: flax, equinox or a plain function.

``NetworkPolicy(apply_fn, params, obs_size, num_actions)``: the logits are
``apply_fn(params, obs)`` for one observation ``[obs_size]`` -> ``[num_actions]``, and theta is
``params`` flattened by ``jax.flatten_util.ravel_pytree`` (so every kernel, the sharding and the
checkpoints keep working on a flat vector; ``unravel(theta)`` gives the pytree back). The
softmax over the logits is the policy, as for the paper's ``MLPPolicy``.

theta_0 is ``ravel(init_fn(key))`` when ``init_fn`` is given (a flax module's own
``module.init``), else N(0, ``init_scale``^2 I) as the paper draws it. ``from_flax(module,
env)`` builds one from a ``flax.linen`` module; an equinox module ``m`` is
``NetworkPolicy(lambda p, x: eqx.combine(p, static)(x), params, ...)`` with
``params, static = eqx.partition(m, eqx.is_array)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree
from jax.tree_util import keystr, tree_flatten_with_path

from ..envs.base import Array, Environment
from .policy import SoftmaxPolicy


@dataclass(frozen=True, eq=False)
class NetworkPolicy(SoftmaxPolicy):
    """A softmax policy whose logits are ``apply_fn(params, obs)`` (module docstring). A run of it
    cannot rebuild its network from a file: ``report``, ``portfolio`` and ``load_policy`` take
    the model.

    Attributes
    ----------
    apply_fn : callable
        ``apply_fn(params, obs) -> logits [num_actions]`` (a flax ``apply``, an equinox call).
    params : pytree
        An example of the parameter pytree: its structure, shapes and dtypes (theta is its
        ``jax.flatten_util.ravel_pytree``).
    obs_size, num_actions : int
    init_fn : callable, optional
        ``init_fn(key) -> params``; without it theta_0 ~ N(0, init_scale^2 I).
    init_scale : float
    name : str
        What reports call it.
    """

    kind = "network"

    apply_fn: Callable[[Any, Array], Array]
    params: Any  # an example of the parameter pytree: its structure, shapes and dtypes
    obs_size: int
    num_actions: int
    init_fn: Callable[[Array], Any] | None = None
    init_scale: float = 1.0
    name: str = "network"
    _unravel: Callable = field(init=False, repr=False)
    _num_params: int = field(init=False, repr=False)
    _jit_logits: Callable = field(init=False, repr=False)

    def __post_init__(self):
        if self.obs_size < 1 or self.num_actions < 1:
            raise ValueError(f"obs_size and num_actions (outputs) must be >= 1, got {self.obs_size}, {self.num_actions}")
        if not self.init_scale > 0:
            raise ValueError(f"init_scale must be > 0, got {self.init_scale}")
        leaves = jax.tree_util.tree_leaves(self.params)
        if not leaves or not all(jnp.issubdtype(jnp.asarray(x).dtype, jnp.floating) for x in leaves):
            raise ValueError("params must be a non-empty pytree of floating-point arrays")
        flat, unravel = ravel_pytree(jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), self.params))
        object.__setattr__(self, "_unravel", unravel)
        object.__setattr__(self, "_num_params", int(flat.size))
        obs = jax.ShapeDtypeStruct((self.obs_size,), jnp.float32)
        try:
            out = jax.eval_shape(self.apply_fn, self.params, obs)
        except Exception as e:  # noqa: BLE001 - the user's function: say what it was given
            raise ValueError(f"apply_fn(params, obs [{self.obs_size}]) failed: {type(e).__name__}: {e}") from None
        if getattr(out, "shape", None) != (self.num_actions,):
            raise ValueError(f"apply_fn(params, obs [{self.obs_size}]) must return logits of shape "
                             f"({self.num_actions},), got {getattr(out, 'shape', type(out))}")
        object.__setattr__(self, "_jit_logits", jax.jit(self.logits))

    @classmethod
    def from_flax(cls, module: Any, env: Environment, key: Array | None = None, *,
                  name: str | None = None) -> "NetworkPolicy":
        """A ``flax.linen`` module mapping ``obs [obs_size]`` to ``[num_actions]`` logits (on a
        continuous task ``[action_size]`` outputs, the mean network of a ``GaussianPolicy``); theta_0
        from ``module.init`` (its own initialisers)."""
        obs = jnp.zeros((env.obs_size,), jnp.float32)
        init_fn = lambda k: module.init(k, obs)  # noqa: E731
        params = init_fn(jax.random.key(0) if key is None else key)
        return cls(module.apply, params, env.obs_size, env.num_actions or env.action_size, init_fn=init_fn,
                   name=name or type(module).__name__)

    @property
    def num_params(self) -> int:
        return self._num_params

    def unravel(self, theta: Array) -> Any:
        """theta ``[num_params]`` -> the parameter pytree."""
        return self._unravel(theta)

    def ravel(self, params: Any) -> Array:
        """The parameter pytree -> theta ``[num_params]`` (float32)."""
        flat, _ = ravel_pytree(jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), params))
        if flat.shape != (self.num_params,):
            raise ValueError(f"params flatten to {flat.shape[0]} numbers, the policy has {self.num_params}")
        return flat

    def param_names(self) -> list[str]:
        """A name per component of theta, e.g. ``params/Dense_0/kernel[0,3]`` (ArviZ coords)."""
        names = []
        for path, leaf in tree_flatten_with_path(self.params)[0]:
            base = keystr(path, simple=True, separator="/") or "theta"
            shape = np.shape(leaf)
            names += [f"{base}[{','.join(map(str, i))}]" if shape else base for i in np.ndindex(*shape)]
        return names

    def init(self, key: Array) -> Array:
        """theta_0: ``ravel(init_fn(key))``, else N(0, init_scale^2 I); float32 ``[num_params]``."""
        if self.init_fn is not None:
            return self.ravel(self.init_fn(key))
        return self.init_scale * jax.random.normal(key, (self.num_params,), jnp.float32)

    def describe(self) -> str:
        return f"network {self.name} with {self.num_params} parameters"

    def logits(self, theta: Array, obs: Array) -> Array:
        """Logits for ``obs [..., obs_size]`` under one theta ``[num_params]``: ``apply_fn`` is
        mapped over the leading axes, so it only ever sees one observation."""
        obs = jnp.asarray(obs, jnp.float32)
        params = self._unravel(jnp.asarray(theta, jnp.float32))
        flat = obs.reshape(-1, self.obs_size)
        out = jax.vmap(lambda o: self.apply_fn(params, o))(flat)
        return out.reshape(*obs.shape[:-1], self.num_actions)

    def numpy_logits(self, theta: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """The same logits on the host (gymnasium play, host rollouts)."""
        return np.asarray(self._jit_logits(np.asarray(theta, np.float32), np.asarray(obs, np.float32)))
