"""Diversity and risk of retained policies, as numbers (docs/design.md §6).

Retained policies are the accepted points of the chains (each acceptance is a new, distinct
theta), after a burn-in. For each one this module runs fresh evaluation episodes and reads
off its behaviour: the state-visitation distribution, the greedy path (grids), the return
distribution (quantiles, CVaR at 10 %), the failure probability and the path length.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial.distance import jensenshannon

from cameo_mcmc.envs.grids import MOVES, GridWorld, shortest_paths
from cameo_mcmc.episodes.rollout import batched_rollout, rollout


def retained_index(accepted: np.ndarray, burn_in: float = 0.5,
                   max_policies: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """(chain, draw) of the accepted points after ``burn_in`` (a fraction of the draws), in
    chain-then-draw order, evenly thinned to at most ``max_policies``."""
    accepted = np.asarray(accepted, bool)
    start = int(burn_in * accepted.shape[1])
    chain, draw = np.nonzero(accepted[:, start:])
    if len(chain) > max_policies:
        pick = np.linspace(0, len(chain) - 1, max_policies).astype(int)
        chain, draw = chain[pick], draw[pick]
    return chain, draw + start


def retained(positions: np.ndarray, accepted: np.ndarray, burn_in: float = 0.5,
             max_policies: int = 200) -> np.ndarray:
    """Accepted thetas after ``burn_in`` (a fraction of the draws), evenly thinned to at most
    ``max_policies``; ``[M, D]`` (possibly empty)."""
    chain, draw = retained_index(accepted, burn_in, max_policies)
    return np.asarray(positions)[chain, draw]


def cosine_similarity(thetas: np.ndarray) -> np.ndarray:
    """Pairwise cosine similarity ``[M, M]`` (the paper's Figs. 2 and 4)."""
    x = np.asarray(thetas, np.float64)
    x = x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)
    return x @ x.T


def mean_offdiagonal(mat: np.ndarray) -> float:
    m = len(mat)
    if m < 2:
        return float("nan")
    return float((mat.sum() - np.trace(mat)) / (m * (m - 1)))


class PolicyBehaviour(NamedTuple):
    returns: np.ndarray  # [M, E] undiscounted returns of the evaluation episodes
    lengths: np.ndarray  # [M, E]
    failed: np.ndarray  # [M, E] bool: the episode ended in failure (cliff/pit, pole fell)
    visits: np.ndarray  # [M, S] state-visitation distribution (cells, or obs histogram bins)


def state_plane(env, obs: np.ndarray | None = None):
    """The two state coordinates that a visitation histogram and a trajectory figure use:
    ``(project, ranges, names)``, ``project(obs [..., d]) -> (a, b)``. Cartpole: cart position x
    pole angle; acrobot: cos theta1, cos theta2; pendulum: angle (0 upright) x angular
    velocity; the mountain car: position x velocity; elsewhere the first two observation
    components over the observation box (or over ``obs``'s range where it has none)."""
    kind = getattr(env, "kind", "generic")  # declared by the environment (``Environment.kind``)
    if kind == "cart-pole":
        return (lambda o: (o[..., 0], o[..., 2])), ((-2.4, 2.4), (-0.21, 0.21)), ("cart position x", "pole angle (rad)")
    if kind == "acrobot":
        return (lambda o: (o[..., 0], o[..., 2])), ((-1.0, 1.0), (-1.0, 1.0)), ("cos theta1", "cos theta2")
    if kind == "pendulum":
        return ((lambda o: (np.arctan2(o[..., 1], o[..., 0]), o[..., 2])), ((-np.pi, np.pi), (-8.0, 8.0)),
                ("angle (rad, 0 upright)", "angular velocity"))
    if kind == "mountain-car":
        return (lambda o: (o[..., 0], o[..., 1])), ((-1.2, 0.6), (-0.07, 0.07)), ("position", "velocity")
    j = 1 if env.obs_size > 1 else 0
    low, high = tuple(getattr(env, "obs_low", ())), tuple(getattr(env, "obs_high", ()))
    if low:
        ranges = ((low[0], high[0]), (low[j], high[j]))
    elif obs is not None and np.size(obs):
        lo, hi = np.min(obs, axis=tuple(range(obs.ndim - 1))), np.max(obs, axis=tuple(range(obs.ndim - 1)))
        ranges = tuple((float(lo[k]), float(hi[k]) + 1e-6) for k in (0, j))
    else:
        ranges = ((-1.0, 1.0), (-1.0, 1.0))
    return (lambda o: (o[..., 0], o[..., j])), ranges, ("observation 0", f"observation {j}")


def _visit_bins(env, obs: np.ndarray, mask: np.ndarray, bins: int = 8, plane=None) -> np.ndarray:
    """Visitation histogram of one policy's episodes: cells on grids, else a 2-D histogram over
    ``state_plane``."""
    if isinstance(env, GridWorld):
        cells = env.index_from_obs(np.asarray(obs))[mask]
        h = np.bincount(cells, minlength=env.num_cells).astype(np.float64)
    else:
        project, ranges, _ = plane or state_plane(env, obs)
        a, b = project(obs[mask])
        h, _, _ = np.histogram2d(a, b, bins=bins, range=[list(ranges[0]), list(ranges[1])])
        h = h.ravel()
    return h / max(h.sum(), 1.0)


def failed_episodes(env, traj) -> np.ndarray:
    """``[..., E]`` bool: the episode failed: fell into the cliff or the pit (grids), never reached
    the goal (acrobot; tasks whose termination is the goal), ended away from upright (the
    pendulum: more than 0.3 rad off at the end), else ended by the task (cartpole's pole fell,
    a Brax hopper fell)."""
    term = np.asarray(traj.terminated)
    if isinstance(env, GridWorld):
        final_cells = env.index_from_obs(np.asarray(traj.final_obs))
        return term & np.isin(final_cells, env.hazards)
    if env.name == "acrobot" or getattr(env, "goal_on_termination", False):
        return ~term
    if env.name == "pendulum":
        final = np.asarray(traj.final_obs)
        return np.abs(np.arctan2(final[..., 1], final[..., 0])) > 0.3
    return term


def evaluate_policies(model, thetas: np.ndarray, rng_key, num_episodes: int = 50) -> PolicyBehaviour:
    """Fresh episodes of every retained policy, one jitted vmap."""
    env, policy = model.env, model.policy
    M = len(thetas)
    if M == 0:
        return PolicyBehaviour(np.zeros((0, num_episodes)), np.zeros((0, num_episodes)),
                               np.zeros((0, num_episodes), bool), np.zeros((0, 0)))
    traj = batched_rollout(env, policy, num_episodes)(jnp.asarray(thetas), jax.random.split(rng_key, M))
    returns = np.asarray(traj.returns(1.0))
    lengths = np.asarray(traj.lengths)
    failed = failed_episodes(env, traj)
    obs, mask = np.asarray(traj.obs), np.asarray(traj.mask)
    plane = None if isinstance(env, GridWorld) else state_plane(env, obs[mask])  # one range for all policies
    visits = np.stack([_visit_bins(env, obs[i], mask[i], plane=plane) for i in range(M)])
    return PolicyBehaviour(returns, lengths, failed, visits)


def risk_profile(b: PolicyBehaviour, alpha: float = 0.1) -> dict[str, np.ndarray]:
    """Per policy: return quantiles, CVaR_alpha (mean of the worst alpha share), failure
    probability, mean path length."""
    r = np.sort(b.returns, axis=1)
    k = max(1, int(np.ceil(alpha * r.shape[1])))
    q = np.quantile(b.returns, [0.05, 0.25, 0.5, 0.75, 0.95], axis=1) if len(r) else np.zeros((5, 0))
    return {
        "mean": b.returns.mean(axis=1), "q05": q[0], "q25": q[1], "median": q[2], "q75": q[3],
        "q95": q[4], "cvar10": r[:, :k].mean(axis=1), "failure_prob": b.failed.mean(axis=1),
        "path_length": b.lengths.mean(axis=1),
    }


def mean_pairwise_js(visits: np.ndarray) -> float:
    """Mean pairwise Jensen-Shannon distance (base 2, in [0, 1]) between visitation laws."""
    m = len(visits)
    if m < 2:
        return float("nan")
    d = [jensenshannon(visits[i], visits[j], base=2) for i in range(m) for j in range(i + 1, m)]
    return float(np.nanmean(d))


def behaviour_logdet(visits: np.ndarray, length_scale: float = 0.5, eps: float = 1e-6) -> float:
    """log det of an RBF kernel over behaviour embeddings (DvD-ES, Parker-Holder et al. 2020):
    K_ij = exp(-||v_i - v_j||^2 / (2 l^2)) on the visitation distributions (L2 distances in
    [0, sqrt 2]), with a fixed length scale so runs compare: 0 when all behaviours are far
    apart, very negative when they coincide."""
    m = len(visits)
    if m < 2:
        return float("nan")
    d2 = ((visits[:, None, :] - visits[None, :, :]) ** 2).sum(-1)
    k = np.exp(-d2 / (2 * length_scale**2))
    sign, logdet = np.linalg.slogdet(k + eps * np.eye(m))
    return float(logdet) if sign > 0 else float("-inf")


def greedy_path(env: GridWorld, policy, theta) -> tuple[int, ...]:
    """Cells visited following the most probable action from the start (grids)."""
    state = env.from_index(env.start)
    path = [env.start]
    step = jax.jit(env.step)
    for _ in range(env.max_steps):
        a = int(policy.greedy(jnp.asarray(theta), env.observe(state)))
        _, state, _, term, _ = step(jax.random.key(0), state, a)
        path.append(int(state.index))
        if bool(term):
            break
    return tuple(path)


def greedy_paths(env: GridWorld, policy, thetas: np.ndarray) -> list[tuple[int, ...]]:
    """``greedy_path`` of many thetas at once (one vmapped scan)."""
    if len(thetas) == 0:
        return []
    cells = np.asarray(_greedy_cells(env, policy)(jnp.asarray(thetas)))
    return [tuple([env.start] + [int(c) for c in row if c >= 0]) for row in cells]


@lru_cache(maxsize=16)
def _greedy_cells(env: GridWorld, policy):
    """The jitted greedy walk of many thetas (cached: one compilation per env and policy)."""

    def one(theta):
        def body(carry, _):
            state, done = carry
            a = policy.greedy(theta, env.observe(state))
            _, nstate, _, term, _ = env.step(jax.random.key(0), state, a)
            nstate = jax.tree.map(lambda n, o: jnp.where(done, o, n), nstate, state)
            return (nstate, done | term), jnp.where(done, -1, nstate.index)

        _, cells = jax.lax.scan(body, (env.from_index(env.start), jnp.bool_(False)), None,
                                length=env.max_steps)
        return cells

    return jax.jit(jax.vmap(one))


def count_shortest_paths(env: GridWorld) -> tuple[int, int]:
    """(number of moves, number of distinct shortest start->goal paths avoiding hazards)."""
    return shortest_paths(env)


def path_risk(env: GridWorld, path: tuple[int, ...]) -> str:
    """"edge" if the path walks next to a hazard for more than one cell, else "safe"."""
    hazards = set(env.hazards)
    near = 0
    for s in path:
        r, c = divmod(s, env.ncols)
        for dr, dc in MOVES:
            rr, cc = r + dr, c + dc
            if 0 <= rr < env.nrows and 0 <= cc < env.ncols and rr * env.ncols + cc in hazards:
                near += 1
                break
    return "edge" if near > 2 else "safe"  # start and goal cells touch the cliff anyway


def path_kinds(env: GridWorld, paths) -> list[str]:
    """Each greedy path's kind: ``"edge"`` or ``"safe"`` (``path_risk``) if it ends on the goal,
    else ``"none"``."""
    return ["none" if not p or p[-1] != env.goal else path_risk(env, tuple(p)) for p in paths]


def goal_reached(env, traj) -> np.ndarray:
    """``[..., E]`` bool: the episode ended on the goal cell (grids), at the flag (tasks whose only
    termination is the goal: ``env.goal_on_termination``); all False elsewhere."""
    if getattr(env, "goal_on_termination", False):
        return np.asarray(traj.terminated)
    if not isinstance(env, GridWorld):
        return np.zeros(np.asarray(traj.mask).shape[:-1], bool)
    lengths = np.asarray(traj.lengths)
    last = np.maximum(lengths - 1, 0)
    nxt = np.asarray(traj.next_obs())
    obs_last = np.take_along_axis(nxt, last[..., None, None], axis=-2)[..., 0, :]
    return (env.index_from_obs(obs_last) == env.goal) & (lengths > 0)


def final_policies(model, thetas: np.ndarray, rng_key, num_episodes: int = 100):
    """One row per policy (e.g. each chain's final theta) scored on ``num_episodes`` fresh
    episodes: mean return, best episode, whether it solves in mean (``model.solved``) and in
    its best episode (the target E[exp(G/T)] is risk-seeking: a policy can win on its best
    episode and fail in mean), the goal rate, and on the grids its greedy path and its kind
    (edge/safe). On a continuous task also the mean-action policy's mean return on the same
    episodes' keys (``mean_action_return``, ``mean_action_solved``: what a user replays) and,
    where the task has a goal, the goal rate. A ``pandas.DataFrame``."""
    import pandas as pd

    thetas = np.asarray(thetas)
    keys = jax.random.split(rng_key, len(thetas))
    traj = batched_rollout(model.env, model.policy, num_episodes)(jnp.asarray(thetas), keys)
    ret = np.asarray(traj.returns(1.0))
    grid = isinstance(model.env, GridWorld)
    best_threshold = model.solved_threshold
    df = pd.DataFrame({
        "mean_return": ret.mean(1), "best_return": ret.max(1),
        "solved_in_mean": np.asarray(model.solved(ret)), "solved_best_episode": ret.max(1) >= best_threshold,
    })
    if model.env.continuous:
        mean_traj = batched_rollout(model.env, model.policy.mean_action(), num_episodes)(jnp.asarray(thetas), keys)
        mean_ret = np.asarray(mean_traj.returns(1.0))
        df["mean_action_return"] = mean_ret.mean(1)
        df["mean_action_solved"] = np.asarray(model.solved(mean_ret))
        if getattr(model.env, "goal_on_termination", False):
            df["goal_rate"] = goal_reached(model.env, traj).mean(1)
            df["mean_action_goal_rate"] = goal_reached(model.env, mean_traj).mean(1)
    if grid:
        df["goal_rate"] = goal_reached(model.env, traj).mean(1)
        paths = greedy_paths(model.env, model.policy, thetas)
        df["greedy_moves"] = [len(p) - 1 if p[-1] == model.env.goal else -1 for p in paths]
        df["greedy_path"] = [path_kind(model.env, p) for p in paths]
        df.attrs["paths"] = paths
    return df


def path_kind(env: GridWorld, path: tuple[int, ...]) -> str:
    """"edge"/"safe" for a path that ends on the goal, else "no goal"."""
    return path_risk(env, path) if path and path[-1] == env.goal else "no goal"


def select(order: np.ndarray, distinct: str, *, thetas, visits, paths, min_distance: float) -> list[int]:
    """Indices of the kept policies, in ``order`` (best first), one per behaviour (``distinct``:
    see the module docstring; ``thetas`` is needed for "theta", ``paths`` for "path")."""
    if distinct == "none":
        return list(order)
    kept: list[int] = []
    if distinct in ("path", "theta"):
        seen = set()
        for i in order:
            key = paths[i] if distinct == "path" else thetas[i].tobytes()
            if key not in seen:
                seen.add(key)
                kept.append(int(i))
        return kept
    for i in order:
        if all(np.nan_to_num(jensenshannon(visits[i], visits[j], base=2)) >= min_distance for j in kept):
            kept.append(int(i))
    return kept


# The start each continuous task's behaviour is read from (``reset_from_uniforms``): the
# mountain car at rest at x = -0.5, the pendulum hanging down at rest.
_BEHAVIOUR_START = {"mountaincar-continuous": (0.5,), "pendulum": (1.0, 0.5)}


def continuous_behaviour(model, thetas: np.ndarray) -> list[str]:
    """One label per policy, of its mean action's episode from the task's standard start: the
    direction of its first move (``L``/``R`` for the car's position, ``+``/``-`` for the
    pendulum's angle) and the number of swings' reversals before the goal (the flag; the
    pendulum within 0.3 rad of upright), with hysteresis (a reversal counts once the position
    has come back 0.02, the angle 0.2 rad: a car that chatters in place is not swinging), e.g.
    ``L1``: back up once, then drive to the flag; ``stuck`` when the goal is never reached.
    Empty for other tasks."""
    env = model.env
    start = _BEHAVIOUR_START.get(env.name)
    if start is None or len(thetas) == 0:
        return []
    traj = _standard_episode(env, model.policy.mean_action(), tuple(start))(jnp.asarray(thetas))
    mask = np.asarray(traj.mask[:, 0])
    nxt = np.asarray(traj.next_obs()[:, 0])
    labels = []
    for m, n in zip(mask, nxt):
        n = n[m]
        if env.name == "mountaincar-continuous":  # reversals of the position by more than 0.02
            coord, goal, band, signs = n[:, 0], np.nonzero(n[:, 0] >= 0.45)[0], 0.02, ("L", "R")
        else:  # of the (unwrapped) angle by more than 0.2 rad
            angle = np.arctan2(n[:, 1], n[:, 0])
            coord, band, signs = np.unwrap(angle), 0.2, ("-", "+")
            goal = np.nonzero(np.abs(angle) < 0.3)[0]
        if not len(goal):
            labels.append("stuck")
            continue
        first, reversals = _reversals(coord[: goal[0] + 1], band)
        labels.append("stuck" if first == 0 else f"{signs[int(first > 0)]}{reversals}")
    return labels


@lru_cache(maxsize=16)
def _standard_episode(env, policy, start: tuple):
    """The jitted mean-action episode of many thetas from the standard start (cached: one
    compilation per env and policy)."""
    H = env.max_steps
    return jax.jit(jax.vmap(lambda th: rollout(env, policy, th, jax.random.key(0), 1,
                                               action_uniforms=jnp.full((1, H, *policy.noise_shape), 0.5),
                                               reset_uniforms=jnp.asarray([start], jnp.float32))))


def _reversals(x: np.ndarray, band: float) -> tuple[int, int]:
    """(direction of the first move, number of reversals) of ``x``, with hysteresis: a move
    counts once ``x`` is ``band`` past its start or its last turning point."""
    direction, extreme, reversals, first = 0, x[0], 0, 0
    for v in x[1:]:
        if direction == 0:
            if abs(v - x[0]) > band:
                direction = first = int(np.sign(v - x[0]))
                extreme = v
        elif (v - extreme) * direction > 0:
            extreme = v  # still moving the same way
        elif (extreme - v) * direction > band:
            reversals, direction, extreme = reversals + 1, -direction, v
    return first, reversals
