"""Functional JAX environments: ``make(name)`` for the paper's four tasks and two of continuous
control (``"pendulum"``, Pendulum-v1; ``"mountaincar-continuous"``, MountainCarContinuous-v0).

``make("gymnax:NAME")`` is a gymnax environment inside the compiled program (the optional
extra ``cameo-mcmc[gymnax]``; ``gymnax_adapter``, and ``GymnaxEnv.wrap`` for a user's own env
with gymnax's API); ``make("brax:NAME")`` a Brax one (the extra ``cameo-mcmc[brax]``;
``brax_adapter``, ``BraxEnv.wrap``); ``make("gymnasium:ID")`` wraps any gymnasium id with a discrete action
space that has no JAX port; its episodes run on the host (see ``gymnasium_adapter``).
"""

from __future__ import annotations

from typing import Any

from .acrobot import Acrobot, AcrobotState
from .base import Environment
from .brax_adapter import BRAX_PREFIX, BraxEnv, brax_env
from .cartpole import CartPole, CartPoleState
from .grids import GridState, GridWorld, cliff, gridworld
from .gymnasium_adapter import GymnasiumEnv
from .gymnax_adapter import GYMNAX_PREFIX, GymnaxEnv, gymnax_env
from .mountain_car import ContinuousMountainCar, MountainCarState
from .pendulum import Pendulum, PendulumState

_REGISTRY = {
    "cartpole": CartPole,
    "acrobot": Acrobot,
    "cliff": cliff,
    "gridworld": gridworld,
    "pendulum": Pendulum,
    "mountaincar-continuous": ContinuousMountainCar,
}
NAMES = tuple(_REGISTRY)
GYMNASIUM_PREFIX = "gymnasium:"


def make(name: str, **kwargs: Any) -> Environment:
    """Build an environment by name: one of ``NAMES``, ``"gymnax:<name>"`` or ``"gymnasium:<id>"``.

    Keyword arguments go to the environment (e.g. ``make("cliff", rewards="gymnasium")``,
    ``make("gridworld", obs="coords")``, ``make("cartpole", max_steps=200)``; for gymnax, fields
    of its parameters: ``make("gymnax:MountainCar-v0", max_steps_in_episode=500)``).
    """
    if not isinstance(name, str):
        raise ValueError(f"name must be a string, one of {NAMES}, got {name!r}")
    if "max_steps" in kwargs and not (isinstance(kwargs["max_steps"], int) and kwargs["max_steps"] >= 1):
        raise ValueError(f"max_steps must be an integer >= 1, got {kwargs['max_steps']!r}")
    if name.startswith(GYMNAX_PREFIX):
        return gymnax_env(name[len(GYMNAX_PREFIX):], **kwargs)
    if name.startswith(BRAX_PREFIX):
        return brax_env(name[len(BRAX_PREFIX):], **kwargs)
    if name.startswith(GYMNASIUM_PREFIX):
        max_steps = int(kwargs.pop("max_steps", 0))
        return GymnasiumEnv(
            name[len(GYMNASIUM_PREFIX):], max_steps=max_steps,
            make_kwargs=tuple(sorted(kwargs.items())),
        )
    if name not in _REGISTRY:
        raise ValueError(
            f"name must be one of {NAMES} (or 'gymnax:<name>' for a gymnax env, 'gymnasium:<id>' for a "
            f"host-side gymnasium env), got {name!r}"
        )
    try:
        return _REGISTRY[name](**kwargs)
    except TypeError as e:
        raise ValueError(f"bad keyword for environment {name!r}: {e}") from None


__all__ = [
    "Acrobot", "AcrobotState", "BRAX_PREFIX", "BraxEnv", "CartPole", "CartPoleState", "ContinuousMountainCar",
    "Environment", "GridState", "GridWorld", "GymnasiumEnv", "GymnaxEnv", "MountainCarState", "NAMES", "Pendulum",
    "PendulumState", "brax_env", "cliff", "gridworld", "gymnax_env", "make",
]
