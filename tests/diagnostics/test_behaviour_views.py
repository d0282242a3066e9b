"""What the retained policies do, drawn (``diagnostics.behaviour_views``): the selection of
distinct behaviours, the most different pair, the acrobot's geometry, the GIF and the paths."""

import io

import matplotlib.pyplot as plt
import jax
import numpy as np
from PIL import Image

from cameo_mcmc import envs, models
from cameo_mcmc.diagnostics import behaviour_views as bv


def test_distinct_keeps_one_per_behaviour_best_first():
    """Two identical visitation laws count once (the better one kept), a different one is
    kept; on the grids a repeated path counts once. Fails if the order were ignored or the
    JS threshold compared the wrong way."""
    visits = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    assert bv.distinct(np.array([1, 0, 2]), visits) == [1, 2]
    assert bv.distinct(np.array([0, 1, 2]), visits, paths=["a", "a", "b"]) == [0, 2]


def test_most_different_pair_is_the_farthest_in_js():
    visits = np.array([[0.5, 0.5, 0.0], [0.4, 0.6, 0.0], [0.0, 0.0, 1.0]])
    a, b, d = bv.most_different_pair(visits, [0, 1, 2])
    assert {a, b} in ({0, 2}, {1, 2}) and np.isclose(d, 1.0)


def test_acrobot_geometry_at_rest_and_upright():
    """Hanging down (theta = 0): tip at (0, -2); both links up (theta1 = pi): tip at (0, 2)."""
    obs = np.array([[1.0, 0.0, 1.0, 0.0, 0, 0], [-1.0, 0.0, 1.0, 0.0, 0, 0]])
    elbow, tip = bv.acrobot_points(obs)
    np.testing.assert_allclose(tip, [[0.0, -2.0], [0.0, 2.0]], atol=1e-12)
    np.testing.assert_allclose(elbow, [[0.0, -1.0], [0.0, 1.0]], atol=1e-12)


def test_paths_figure_and_gif_draw():
    """The paths figure has a panel per path; the GIF decodes with more than one frame."""
    env = envs.make("gridworld")
    fig = bv.paths_figure(env, [(0, 1, 2, 3, 7, 11, 15), (0, 4, 8, 12, 13, 14, 15)], [3, 1])
    assert len([ax for ax in fig.axes if ax.get_visible()]) >= 2
    plt.close(fig)

    class Model:  # the GIF reads only the env's kind
        def __init__(self, kind):
            self.env = type("Env", (), {"kind": kind})()

    ep = np.stack([np.linspace(-1, 1, 12), np.zeros(12), np.linspace(-0.1, 0.1, 12), np.zeros(12)], -1)
    car = np.stack([np.linspace(-0.5, 0.5, 12), np.zeros(12)], -1)
    swing = np.stack([np.cos(np.linspace(3, 0, 12)), np.sin(np.linspace(3, 0, 12)), np.zeros(12)], -1)
    for name, e in (("cart-pole", ep), ("mountain-car", car), ("pendulum", swing)):
        gif = bv.animation_gif(Model(name), e, e[::-1], ("a", "b"), max_frames=6)
        im = Image.open(io.BytesIO(gif))
        assert im.format == "GIF" and getattr(im, "n_frames", 1) > 1
    assert bv.animation_gif(Model("generic"), ep, ep, ("a", "b")) is None  # nothing it can draw


def test_figures_follow_the_envs_declared_kind():
    """A gymnax model's report draws its own kind of figure: gymnax's MountainCar its position
    x velocity plane and the car on its hill, a task of no known kind (Catch) its first two
    observation components and no animation. Fails if the drawing were picked by the model's
    name with acrobot's tip as what everything else gets."""
    car = models.get("gymnax:MountainCar-v0")
    assert car.env.kind == "mountain-car" and models.get("acrobot").env.kind == "acrobot"
    thetas = np.stack([car.policy.init(jax.random.key(i)) for i in range(2)])
    eps = bv.episodes(car, thetas, jax.random.key(3))
    fig = bv.trajectories_figure(car, eps, ["a", "b"])
    assert (fig.axes[0].get_xlabel(), fig.axes[0].get_ylabel()) == ("position", "velocity")
    assert bv.animation_gif(car, eps[0], eps[1], ("a", "b"), max_frames=3)[:3] == b"GIF"
    catch = models.get("gymnax:Catch-bsuite", solved_threshold=1.0)
    assert catch.env.kind == "generic"
    eps = bv.episodes(catch, np.stack([catch.policy.init(jax.random.key(i)) for i in range(2)]), jax.random.key(4))
    fig = bv.trajectories_figure(catch, eps, ["a", "b"])
    assert fig.axes[0].get_xlabel() == "observation 0" and "tip" not in fig.axes[0].get_ylabel()
    assert bv.animation_gif(catch, eps[0], eps[1], ("a", "b")) is None
