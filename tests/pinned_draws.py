"""The pinned draws: a few short chains of the pm, mcwm, cameo and pt-pm kernels for fixed keys.

``python tests/pinned_draws.py`` rewrites ``tests/data/pinned_draws.npz``; the test
(``tests/test_pinned_draws.py``) recomputes them and compares. A refactoring that changes
no behaviour leaves them as they are; one that changes a key stream, an acceptance
decision or a proposal does not.
"""

from __future__ import annotations

import os

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models

PATH = os.path.join(os.path.dirname(__file__), "data", "pinned_draws.npz")

CASES = {
    # name: (model, kernel, hyperparameters, num_chains, num_steps)
    "pm": ("gridworld", "pm", dict(num_episodes=4, prior="flat"), 2, 12),
    "mcwm": ("cartpole", "mcwm", dict(num_episodes=3), 2, 6),
    "cameo": ("gridworld", "cameo-paper", dict(num_episodes=4, mu=0.5, refresh_current=True, prior="flat"), 2, 8),
    "pt-pm": ("cliff", "pt-pm", dict(num_levels=3, num_episodes=3), 2, 6),
}


def draws(name: str) -> dict[str, np.ndarray]:
    """The positions and acceptance flags of case ``name`` (``CASES``)."""
    model_name, kernel, hyper, chains, steps = CASES[name]
    model = models.get(model_name)
    algo = model.algorithm(kernel, **hyper)
    r = cm.sample(algo, jax.random.key(2026), num_chains=chains, num_steps=steps, progress=False)
    info = r.infos.cold if hasattr(r.infos, "cold") else r.infos
    return {"positions": np.asarray(r.positions), "is_accepted": np.asarray(info.is_accepted)}


if __name__ == "__main__":
    out = {}
    for name in CASES:
        for field, value in draws(name).items():
            out[f"{name}/{field}"] = value
        print(name, out[f"{name}/positions"].shape, "accepted", int(out[f"{name}/is_accepted"].sum()))
    np.savez(PATH, **out)
