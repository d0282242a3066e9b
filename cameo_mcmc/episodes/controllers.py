"""Hand-built parameter vectors for known-good policies (benchmarks, tests, sanity checks).

They are written in the MLP's own layout, so they are ordinary points of the sampler's
parameter space: a linear controller z = k . obs is carried by two ReLU units (z and -z)
and the output layer turns z into a logit gap, pi(push right) = sigmoid(sharpness * z).
"""

from __future__ import annotations

import numpy as np

from .policy import MLPPolicy


def cartpole_balancer(policy: MLPPolicy, gain: float = 2.0, sharpness: float = 8.0) -> np.ndarray:
    """theta of a stochastic CartPole controller; gain >= 2 balances for all 500 steps,
    a small gain (0.25) lets the pole fall long before the horizon."""
    if policy.layer_sizes[0] != 4 or policy.num_actions != 2 or len(policy.hidden) != 1 or policy.hidden[0] < 2:
        raise ValueError(
            f"policy must be a CartPole MLP with one hidden layer of >= 2 units, got layers {policy.layer_sizes}"
        )
    h = policy.hidden[0]
    z = np.array([0.0, 0.3, 1.0, 0.6]) * gain  # x, x_dot, theta, theta_dot
    W1 = np.zeros((4, h))
    W1[:, 0] = z
    W1[:, 1] = -z
    W2 = np.zeros((h, 2))
    W2[0, 1] = sharpness
    W2[1, 0] = sharpness
    return np.concatenate([W1.ravel(), np.zeros(h), W2.ravel(), np.zeros(2)]).astype(np.float32)
