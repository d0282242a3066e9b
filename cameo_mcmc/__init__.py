"""cameo-mcmc: sample many optimal RL policies with Metropolis-Hastings (CAMEO, EUSIPCO 2022)."""

from . import envs
from .estimators import EpisodeSummary, UtilityEstimator, log_mean_exp_utility
from .cameo import cameo
from .curiosity import Curiosity
from .mcwm import mcwm
from .policy import MLPPolicy
from .priors import box_log_prior
from .pseudo_marginal import as_top_level_api as pseudo_marginal
from .rollout import Trajectories, rollout
from .sampler import SampleResult, sample, sample_budget

__version__ = "0.1.0"

__all__ = [
    "Curiosity", "EpisodeSummary", "MLPPolicy", "cameo", "SampleResult", "Trajectories", "UtilityEstimator",
    "box_log_prior", "envs", "log_mean_exp_utility", "mcwm", "pseudo_marginal", "rollout",
    "sample", "sample_budget", "__version__",
]
