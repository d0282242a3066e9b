"""Deterministic grid worlds: the cliff (CliffWalking-v1's layout) and the paper's gridworld.

Cells use gymnasium's numbering, ``index = row * ncols + col``; actions are
0 up, 1 right, 2 down, 3 left, and a move off the grid stays in place.

Rewards (the paper's Table I):
- ``rewards="paper"``: -1 per move; the move entering the goal gets +10 (not -1 + 10),
  the move entering a hazard (cliff or pit) -10; the goal terminates, a hazard per ``pit``.
- ``rewards="gymnasium"`` (cliff only): CliffWalking-v1 exactly: -1 per move, -100 and
  back to the start on the cliff without terminating, termination on the goal.

Hazard semantics under the paper's rewards, ``pit=``: ``"terminal"`` (entering a hazard
ends the episode with -10) or ``"restart"`` (CliffWalking's rule with the paper's reward:
-10 and back to the start, the episode goes on). The paper gives the rewards but not the
rule; under "terminal" the one-move suicide (return -10) is a deep trap of the target
(it beats wandering to the time limit by exp(90 / T)), under "restart" it does not exist.

Observations: ``obs="onehot"`` (a one-hot vector of the cell) or ``obs="coords"``
(row and column scaled to [-1, 1]).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import jax.numpy as jnp
import numpy as np

from .base import Array, Environment

# (d_row, d_col) for up, right, down, left.
MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))
OBS_MODES = ("onehot", "coords")
REWARD_MODES = ("paper", "gymnasium")
PIT_MODES = ("terminal", "restart")


class GridState(NamedTuple):
    index: Array  # int32 cell, row * ncols + col
    time: Array  # int32


@dataclass(frozen=True)
class GridWorld(Environment):
    name: str = "grid"
    kind: ClassVar[str] = "grid"
    ends_early: ClassVar[bool] = True  # the goal (or the pit) ends an episode
    tabular: ClassVar[bool] = True  # a step is a table lookup: the slot pool does not pay (0.50x)
    nrows: int = 4
    ncols: int = 4
    start: int = 0
    goal: int = 15
    hazards: tuple[int, ...] = (5,)
    rewards: str = "paper"
    obs: str = "onehot"
    pit: str = "terminal"
    max_steps: int = 50
    num_actions: int = 4
    move_reward: float = -1.0
    goal_reward: float = 10.0
    hazard_reward: float = -10.0
    gymnasium_cliff_reward: float = -100.0

    def __post_init__(self):
        if self.obs not in OBS_MODES:
            raise ValueError(f"obs must be one of {OBS_MODES}, got {self.obs!r}")
        if self.rewards not in REWARD_MODES:
            raise ValueError(f"rewards must be one of {REWARD_MODES}, got {self.rewards!r}")
        if self.pit not in PIT_MODES:
            raise ValueError(f"pit must be one of {PIT_MODES}, got {self.pit!r}")
        if self.rewards == "gymnasium" and self.pit != "restart":
            raise ValueError("rewards='gymnasium' is CliffWalking-v1, whose cliff restarts: "
                             "pass pit='restart' (or leave both to their defaults)")

    @property
    def num_cells(self) -> int:
        return self.nrows * self.ncols

    @property
    def obs_size(self) -> int:  # type: ignore[override]
        return self.num_cells if self.obs == "onehot" else 2

    def from_index(self, s) -> GridState:
        """State at cell ``s`` (gymnasium's numbering), time 0."""
        return GridState(jnp.asarray(s, jnp.int32), jnp.zeros((), jnp.int32))

    def observe(self, state: GridState) -> Array:
        if self.obs == "onehot":
            return (jnp.arange(self.num_cells) == state.index).astype(jnp.float32)
        row, col = jnp.divmod(state.index, self.ncols)
        scale = lambda v, n: 2.0 * v / max(n - 1, 1) - 1.0  # noqa: E731
        return jnp.stack([scale(row, self.nrows), scale(col, self.ncols)]).astype(jnp.float32)

    def index_from_obs(self, obs: Array) -> Array:
        """The cell of an observation (inverse of ``observe``), ``[...]`` int32; numpy in, numpy
        out (the reports read many episodes' cells: no eager JAX op, no compile, per call)."""
        xp = np if isinstance(obs, np.ndarray) else jnp
        if self.obs == "onehot":
            return xp.argmax(obs, axis=-1).astype(np.int32)
        unscale = lambda v, n: xp.round((v + 1.0) * max(n - 1, 1) / 2.0)  # noqa: E731
        row = unscale(obs[..., 0], self.nrows)
        col = unscale(obs[..., 1], self.ncols)
        return (row * self.ncols + col).astype(np.int32)

    def reset(self, key: Array) -> tuple[Array, GridState]:
        state = self.from_index(self.start)
        return self.observe(state), state

    def _is_hazard(self, index: Array) -> Array:
        return jnp.isin(index, jnp.asarray(self.hazards, jnp.int32))

    def step(self, key: Array, state: GridState, action: Array):
        self.check_action(action)
        a = jnp.clip(jnp.asarray(action, jnp.int32), 0, 3)
        moves = jnp.asarray(MOVES, jnp.int32)
        row, col = jnp.divmod(state.index, self.ncols)
        row = jnp.clip(row + moves[a, 0], 0, self.nrows - 1)
        col = jnp.clip(col + moves[a, 1], 0, self.ncols - 1)
        moved = (row * self.ncols + col).astype(jnp.int32)
        hazard = self._is_hazard(moved)
        at_goal = moved == self.goal
        if self.rewards == "paper":
            reward = jnp.where(
                hazard, self.hazard_reward, jnp.where(at_goal, self.goal_reward, self.move_reward)
            )
            if self.pit == "terminal":
                index = moved
                terminated = hazard | at_goal
            else:  # back to the start, the episode goes on
                index = jnp.where(hazard, jnp.int32(self.start), moved)
                terminated = at_goal
        else:  # CliffWalking-v1
            index = jnp.where(hazard, jnp.int32(self.start), moved)
            reward = jnp.where(hazard, self.gymnasium_cliff_reward, self.move_reward)
            terminated = at_goal & ~hazard
        time = state.time + 1
        new_state = GridState(index, time)
        return (
            self.observe(new_state),
            new_state,
            reward.astype(jnp.float32),
            terminated,
            self._truncated(time),
        )


def shortest_paths(env: GridWorld) -> tuple[int, int]:
    """(moves, number of distinct shortest start->goal paths avoiding hazards), by BFS;
    (-1, 0) if the goal cannot be reached."""
    dist, ways = {env.start: 0}, {env.start: 1}
    queue = deque([env.start])
    while queue:
        s = queue.popleft()
        if s == env.goal:
            continue
        r, c = divmod(s, env.ncols)
        for dr, dc in MOVES:
            rr, cc = r + dr, c + dc
            if not (0 <= rr < env.nrows and 0 <= cc < env.ncols):
                continue  # an off-grid move stays put: never on a shortest path
            n = rr * env.ncols + cc
            if n in env.hazards:
                continue
            if n not in dist:
                dist[n], ways[n] = dist[s] + 1, 0
                queue.append(n)
            if dist[n] == dist[s] + 1:
                ways[n] += ways[s]
    return dist.get(env.goal, -1), ways.get(env.goal, 0)


def optimal_return(env: GridWorld) -> float:
    """The best undiscounted return: the shortest path's."""
    moves, _ = shortest_paths(env)
    if env.rewards == "paper":
        return (moves - 1) * env.move_reward + env.goal_reward
    return moves * env.move_reward


def cliff(rewards: str = "paper", obs: str = "onehot", max_steps: int = 100,
          pit: str | None = None) -> GridWorld:
    """4x12 cliff of Sutton & Barto / CliffWalking-v1: start 36, goal 47, cliff 37..46.
    ``pit``: "terminal" (default with the paper's rewards) or "restart" (always with
    ``rewards="gymnasium"``)."""
    if pit is None:
        pit = "restart" if rewards == "gymnasium" else "terminal"
    return GridWorld(
        name="cliff",
        nrows=4,
        ncols=12,
        start=36,
        goal=47,
        hazards=tuple(range(37, 47)),
        rewards=rewards,
        obs=obs,
        max_steps=max_steps,
        pit=pit,
    )


def gridworld(obs: str = "onehot", max_steps: int = 50, rewards: str = "paper",
              pit: str = "terminal") -> GridWorld:
    """The paper's 4x4 gridworld: start 0, goal 15, a pit at 5 (``pit``: "terminal" or
    "restart")."""
    if rewards != "paper":
        raise ValueError(
            f"rewards must be 'paper' for gridworld (only the cliff has a gymnasium "
            f"counterpart), got {rewards!r}"
        )
    return GridWorld(
        name="gridworld", nrows=4, ncols=4, start=0, goal=15, hazards=(5,), obs=obs,
        max_steps=max_steps, pit=pit,
    )
