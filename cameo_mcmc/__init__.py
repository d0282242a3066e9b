"""cameo-mcmc: sample many optimal RL policies with Metropolis-Hastings (CAMEO, EUSIPCO 2022)."""

from . import envs
from .policy import MLPPolicy
from .rollout import Trajectories, rollout

__version__ = "0.1.0"

__all__ = ["MLPPolicy", "Trajectories", "envs", "rollout", "__version__"]
