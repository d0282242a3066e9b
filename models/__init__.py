"""The paper's four problems, ready to sample: ``cameo_mcmc.models.get(name)``.

Defaults (``model.defaults``) are the kernels' hyperparameters:
``sigma`` (sigma_p: the scale of theta_0 ~ N(0, sigma_p^2 I) and of the random-walk
proposal theta' ~ N(theta, sigma_p^2 I), as in the paper), ``num_episodes`` N (20, the
paper's), ``temperature`` T of U = exp(R / T), ``gamma``, ``num_steps`` K (200 for cartpole
and 500 for acrobot, the paper's), and for CAMEO ``mu``.

``solved(returns)``: the mean undiscounted return of evaluation episodes reaches
gymnasium's threshold (CartPole-v1 475, Acrobot-v1 -100) or, on the grids, the optimal
return less one move (shortest path found by breadth-first search).
"""

from __future__ import annotations

from typing import Any

from cameo_mcmc import envs
from cameo_mcmc.policy import MLPPolicy

from .model import Model, grid_optimal_return

NAMES = ("cartpole", "acrobot", "cliff", "gridworld")

# Hyperparameters shared by the four problems unless overridden below.
_COMMON = dict(num_episodes=20, gamma=1.0, mu=0.5)

_DEFAULTS = {
    "cartpole": dict(sigma=0.5, temperature=10.0, num_steps=200),
    "acrobot": dict(sigma=0.5, temperature=10.0, num_steps=500),
    "cliff": dict(sigma=0.5, temperature=1.0, num_steps=500),
    "gridworld": dict(sigma=0.5, temperature=1.0, num_steps=500),
}

_THRESHOLDS = {"cartpole": 475.0, "acrobot": -100.0}


def get(name: str, *, prior: Any = "box", hidden: tuple[int, ...] = (8,), **env_kwargs: Any) -> Model:
    """One of ``NAMES``. ``prior``: ``"box"`` (the paper's, default), ``"flat"``, a numpyro
    distribution or a callable; ``env_kwargs`` go to ``envs.make`` (e.g. ``obs="coords"``)."""
    if name not in NAMES:
        raise ValueError(f"name must be one of {NAMES}, got {name!r}")
    env = envs.make(name, **env_kwargs)
    defaults = {**_COMMON, **_DEFAULTS[name]}
    policy = MLPPolicy.for_env(env, hidden=hidden, init_scale=defaults["sigma"])
    if name in _THRESHOLDS:
        threshold = _THRESHOLDS[name]
    else:
        threshold = grid_optimal_return(env) + env.move_reward  # within one move of optimal
    model = Model(name=name, env=env, policy=policy, prior=prior, defaults=defaults,
                  solved_threshold=float(threshold))
    model.log_prior  # validate the prior now, not inside a trace
    return model


__all__ = ["Model", "NAMES", "get", "grid_optimal_return"]
