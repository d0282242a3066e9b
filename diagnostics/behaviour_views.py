"""What the retained policies *do*: trajectories, an animation, grid paths.

The paper's own complaint: "when visualizing the succeeding agents on Cartpole and Acrobot, it
is not obvious if they effectively adopt different behaviours". For a handful of distinct
policies (one per behaviour, as in ``cameo_mcmc.portfolio``) this module draws one episode
each in state space (cart position x pole angle; the acrobot's tip), animates the most
different pair side by side (the largest Jensen-Shannon distance between visitation laws,
the behaviour distance of ``behaviour.mean_pairwise_js``) as a GIF drawn with matplotlib
(gymnasium's ``rgb_array`` needs pygame, not a dependency), and draws each distinct grid path.
"""

from __future__ import annotations

import io

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial.distance import jensenshannon  # noqa: E402

from cameo_mcmc.envs.grids import GridWorld  # noqa: E402
from cameo_mcmc.episodes.rollout import batched_rollout  # noqa: E402

from .behaviour import select, state_plane  # noqa: E402

COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def distinct(order: np.ndarray, visits: np.ndarray, paths=None, *, max_policies: int = 6,
             min_distance: float = 0.2) -> list[int]:
    """One policy per behaviour, best first: the same selection as ``cameo_mcmc.portfolio``
    (a distinct greedy path on the grids, else visitation JS distance >= ``min_distance``)."""

    how = "visits" if paths is None else "path"
    return select(order, how, thetas=None, visits=visits, paths=paths, min_distance=min_distance)[:max_policies]


def most_different_pair(visits: np.ndarray, idx: list[int]) -> tuple[int, int, float]:
    """The pair of ``idx`` with the largest JS distance between visitation laws."""
    best = (idx[0], idx[-1], -1.0)
    for a in range(len(idx)):
        for b in range(a + 1, len(idx)):
            d = float(np.nan_to_num(jensenshannon(visits[idx[a]], visits[idx[b]], base=2)))
            if d > best[2]:
                best = (idx[a], idx[b], d)
    return best


def episodes(model, thetas: np.ndarray, rng_key) -> list[np.ndarray]:
    """One episode per theta: its observations ``[length + 1, obs_size]`` (the final one included)."""
    keys = jax.random.split(rng_key, len(thetas))
    traj = batched_rollout(model.env, model.policy, 1)(np.asarray(thetas), keys)
    obs, mask, final = np.asarray(traj.obs[:, 0]), np.asarray(traj.mask[:, 0]), np.asarray(traj.final_obs[:, 0])
    return [np.concatenate([obs[i][mask[i]], final[i][None]]) for i in range(len(thetas))]


def acrobot_points(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elbow and tip positions ``[T, 2]`` from Acrobot-v1 observations (links of length 1,
    angles from the downward vertical; gymnasium's ``render`` geometry, y up)."""
    t1 = np.arctan2(obs[:, 1], obs[:, 0])
    t2 = np.arctan2(obs[:, 3], obs[:, 2])
    elbow = np.stack([np.sin(t1), -np.cos(t1)], -1)
    tip = elbow + np.stack([np.sin(t1 + t2), -np.cos(t1 + t2)], -1)
    return elbow, tip


def trajectories_figure(model, eps: list[np.ndarray], labels: list[str]):
    """State-space paths of several policies overlaid: acrobot's tip position (the goal line at
    height 1), elsewhere the task's ``behaviour.state_plane`` (cartpole's cart position x pole
    angle, the pendulum's angle x angular velocity, the mountain car's position x velocity)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    env = model.env
    acrobot = env.kind == "acrobot"
    project, ranges, names = state_plane(env, np.concatenate(eps) if eps else None)
    for k, (o, lab) in enumerate(zip(eps, labels)):
        c = COLORS[k % len(COLORS)]
        a, b = acrobot_points(o)[1].T if acrobot else project(o)
        ax.plot(a, b, color=c, lw=0.8 if acrobot else 1, alpha=0.8 if acrobot else 1, label=lab)
        ax.plot(a[-1], b[-1], "x", color=c)
    if acrobot:
        ax.axhline(1.0, color="k", ls="--", lw=0.8)
        ax.set(xlabel="tip x", ylabel="tip height", xlim=(-2.1, 2.1), ylim=(-2.1, 2.1), aspect="equal")
    else:
        ax.set(xlabel=names[0], ylabel=names[1], xlim=ranges[0], ylim=ranges[1])
        if env.kind == "mountain-car":
            ax.axvline(0.45 if env.continuous else 0.5, color="k", ls="--", lw=0.8)  # the flag
    ax.legend(fontsize=7, loc="best")
    ax.set_title("one episode of each distinct policy (x: where it ended)", fontsize=9)
    fig.tight_layout()
    return fig


ANIMATED = ("cart-pole", "acrobot", "pendulum", "mountain-car")  # the env kinds animation_gif draws


def animation_gif(model, ep_a: np.ndarray, ep_b: np.ndarray, labels: tuple[str, str],
                  max_frames: int = 60, dpi: int = 72) -> bytes | None:
    """Two policies side by side, one episode each, as an animated GIF (bytes); None for a task
    it cannot draw (its env's ``kind`` not in ``ANIMATED``)."""
    from PIL import Image

    kind = model.env.kind
    if kind not in ANIMATED:
        return None
    n = max(len(ep_a), len(ep_b))
    steps = np.unique(np.linspace(0, n - 1, min(max_frames, n)).astype(int))
    fig, axes = plt.subplots(1, 2, figsize=(6, 2.8), dpi=dpi)
    artists = []
    for ax, lab in zip(axes, labels):
        ax.set_xticks([]), ax.set_yticks([])
        if kind == "mountain-car":
            xs = np.linspace(-1.2, 0.6, 100)
            ax.plot(xs, 0.45 * np.sin(3 * xs) + 0.55, color="k", lw=1)
            ax.plot([0.45, 0.45], [0.45 * np.sin(1.35) + 0.55, 0.45 * np.sin(1.35) + 0.75], color="tab:red")
            ax.set(xlim=(-1.25, 0.65), ylim=(0, 1.1))
            car, = ax.plot([], [], "s", color="tab:blue", ms=8)
            artists.append((car,))
        elif kind == "pendulum":
            ax.set(xlim=(-1.2, 1.2), ylim=(-1.2, 1.2), aspect="equal")
            rod, = ax.plot([], [], "o-", color="tab:orange", lw=3)
            artists.append((rod,))
        elif kind == "cart-pole":
            ax.set(xlim=(-2.4, 2.4), ylim=(-0.4, 1.4), aspect="equal")
            ax.axhline(-0.1, color="k", lw=0.8)
            cart = plt.Rectangle((0, -0.1), 0.4, 0.2, color="0.3")
            ax.add_patch(cart)
            pole, = ax.plot([], [], color="tab:orange", lw=3)
            artists.append((cart, pole))
        else:
            ax.set(xlim=(-2.2, 2.2), ylim=(-2.2, 2.2), aspect="equal")
            ax.axhline(1.0, color="k", ls="--", lw=0.8)
            links, = ax.plot([], [], "o-", color="tab:blue", lw=3)
            artists.append((links,))
        ax.set_title(lab, fontsize=8)
    text = fig.suptitle("", fontsize=8)
    frames = []
    for t in steps:
        for ep, art in zip((ep_a, ep_b), artists):
            o = ep[min(t, len(ep) - 1)]
            if kind == "mountain-car":
                x = float(o[0])
                art[0].set_data([x], [0.45 * np.sin(3 * x) + 0.55])
            elif kind == "pendulum":  # (cos th, sin th): th from upright, counterclockwise
                art[0].set_data([0, -float(o[1])], [0, float(o[0])])
            elif kind == "cart-pole":
                cart, pole = art
                x, th = float(o[0]), float(o[2])
                cart.set_x(x - 0.2)
                pole.set_data([x, x + np.sin(th)], [0.1, 0.1 + np.cos(th)])
            else:
                elbow, tip = acrobot_points(o[None])
                art[0].set_data([0, elbow[0, 0], tip[0, 0]], [0, elbow[0, 1], tip[0, 1]])
        text.set_text(f"step {t}")
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        frames.append(Image.fromarray(rgba[..., :3]).convert("P", palette=Image.Palette.ADAPTIVE))
    plt.close(fig)
    buf = io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=80, loop=0)
    return buf.getvalue()


def paths_figure(env: GridWorld, paths: list[tuple[int, ...]], counts: list[int], max_paths: int = 12):
    """Each distinct goal path on the grid (hazards in red, start S, goal G), with how many
    retained policies take it."""
    paths = paths[:max_paths]
    cols = min(4, len(paths))
    rows = -(-len(paths) // cols)
    w = 2.6 * env.ncols / max(env.nrows, 1)
    fig, axes = plt.subplots(rows, cols, figsize=(min(w, 4.5) * cols, 2.2 * rows), squeeze=False)
    hazard = np.zeros((env.nrows, env.ncols))
    for h in env.hazards:
        hazard[divmod(h, env.ncols)] = 1
    for ax in axes.ravel():
        ax.axis("off")
    for k, (p, n) in enumerate(zip(paths, counts)):
        ax = axes.ravel()[k]
        ax.imshow(hazard, cmap="Reds", vmin=0, vmax=1.5)
        rc = np.array([divmod(s, env.ncols) for s in p])
        ax.plot(rc[:, 1], rc[:, 0], "-o", color=COLORS[k % len(COLORS)], ms=3, lw=2)
        for cell, lab in ((env.start, "S"), (env.goal, "G")):
            r, c = divmod(cell, env.ncols)
            ax.text(c, r, lab, ha="center", va="center", fontsize=8, weight="bold")
        ax.set_title(f"{len(p) - 1} moves, {n} polic{'y' if n == 1 else 'ies'}", fontsize=8)
        ax.axis("on"), ax.set_xticks([]), ax.set_yticks([])
    fig.tight_layout()
    return fig
