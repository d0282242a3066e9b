"""The episode engines behind one call: which program simulates a batch of episodes.

``episodes(engine, env, policy, theta, key, n, ...)`` gives the episodes of ``rollout(env,
policy, theta, key, n, ...)`` from one of two engines:

- ``"lockstep"``: ``rollout``, every episode of a batch stepped until the longest has ended
  (``episodes.rollout``); it keeps the trajectories (observations, actions, log-probabilities)
  that the paper's Phi, the trajectory bootstrap, the novelty counts and the gradient read;
- ``"pool"``: the slot pool (``episodes.pool``), a batch's episodes as jobs on slots that refill
  as episodes end; the same rewards, lengths and end flags, no trajectories. ``"pool:S"`` fixes
  S slots; ``"pool"`` picks them from the batch (``auto_slots``) and runs a batch too small to
  fill them in lock-step.

Both draw every episode from the same streams of ``key`` (or the given uniforms), so the engine
changes the cost, never the episodes, the estimator or the target (tests/episodes/test_pool.py,
tests/episodes/test_engines.py). ``"auto"`` (every kernel's default) is ``resolve``'s rule, measured
in docs/benchmarks.md ("The episode engine's rule"): the pool where the episodes end at different
times and a step costs more than the pool's bookkeeping (``env.ends_early`` and not
``env.tabular``: cartpole, acrobot), lock-step elsewhere (the grids, whose step is a table lookup;
MountainCarContinuous, where the pool measured 0.93x; Pendulum and Brax, whose episodes all last
the horizon) and wherever the caller needs trajectories.
"""

from __future__ import annotations

from ..envs.base import Array, Environment
from .policy import MLPPolicy
from .pool import EpisodeResults, pool_rollout
from .rollout import Trajectories, rollout

__all__ = ["ENGINES", "check_engine", "episodes", "pool_pays", "resolve", "slots_of"]

ENGINES = ("auto", "lockstep", "pool")


def check_engine(engine: object) -> str:
    """``engine`` if it names an engine (``ENGINES``, or ``"pool:S"`` with S >= 1 slots), else a
    one-line ``ValueError``."""
    if isinstance(engine, str):
        if engine in ENGINES:
            return engine
        name, _, slots = engine.partition(":")
        if name == "pool" and slots.isdigit() and int(slots) >= 1:
            return f"pool:{int(slots)}"
    raise ValueError(f"engine must be one of {', '.join(ENGINES)} or pool:SLOTS (SLOTS >= 1), got {engine!r}")


def pool_pays(env: Environment) -> bool:
    """The rule ``"auto"`` follows: the pool where episodes end at different times
    (``env.ends_early``) and a step is more than a table lookup (not ``env.tabular``), for a
    JAX environment (docs/benchmarks.md, "The episode engine's rule")."""
    return bool(getattr(env, "ends_early", False)) and not getattr(env, "tabular", False) \
        and not getattr(env, "host", False)


def resolve(engine: object, env: Environment, needs_trajectories: str | None = None) -> str:
    """The engine a kernel runs: ``"auto"`` by ``pool_pays`` (lock-step where the kernel needs
    trajectories), the others as given. ``needs_trajectories`` names what reads them (the
    kernel, for the message): a pool engine given there is a one-line ``ValueError``."""
    engine = check_engine(engine)
    if engine == "auto":
        return "pool" if pool_pays(env) and needs_trajectories is None else "lockstep"
    if engine != "lockstep":
        if needs_trajectories is not None:
            raise ValueError(f"engine={engine!r} keeps no trajectories and {needs_trajectories} reads them: "
                             f"use engine='lockstep' (or 'auto')")
        if getattr(env, "host", False):
            raise ValueError(f"engine={engine!r} runs JAX environments; a host-side (gymnasium) env uses 'lockstep'")
    return engine


def slots_of(engine: str) -> int | None:
    """The slots of ``"pool:S"``; None for ``"pool"`` (picked from the batch)."""
    _, _, slots = engine.partition(":")
    return int(slots) if slots else None


def episodes(engine: str, env: Environment, policy: MLPPolicy, theta: Array, key: Array, num_episodes: int, *,
             action_uniforms: Array | None = None,
             reset_uniforms: Array | None = None) -> Trajectories | EpisodeResults:
    """The episodes of ``rollout(env, policy, theta, key, num_episodes, ...)`` from ``engine``
    (a resolved one: ``"lockstep"``, ``"pool"`` or ``"pool:S"``); ``.returns(gamma)`` and
    ``.lengths`` as ``Trajectories`` has them. Vmapped over chains, a pool engine runs every
    chain's episodes in one pool."""
    if engine == "lockstep":
        return rollout(env, policy, theta, key, num_episodes, action_uniforms=action_uniforms,
                       reset_uniforms=reset_uniforms)
    return pool_rollout(env, policy, theta, key, num_episodes, num_slots=slots_of(engine),
                        action_uniforms=action_uniforms, reset_uniforms=reset_uniforms)
