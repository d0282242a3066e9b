"""cameo-mcmc: sample many optimal RL policies with Metropolis-Hastings (CAMEO, EUSIPCO 2022)."""

from . import envs, tempering
from .estimators import EpisodeSummary, UtilityEstimator, log_mean_exp_utility
from .cameo import cameo
from .curiosity import Curiosity
from .mcwm import mcwm
from .policy import MLPPolicy
from .portfolio import load as load_portfolio, load_policy, portfolio, save as save_portfolio
from .priors import box_log_prior
from .pseudo_marginal import as_top_level_api as pseudo_marginal
from .rollout import Trajectories, rollout
from .sampler import SampleResult, sample, sample_budget

__version__ = "0.1.0"

_SUBPACKAGES = ("models", "diagnostics", "reproduce", "bootstrap", "curiosity", "priors", "estimators")


def __getattr__(name: str):
    """``cameo_mcmc.models`` and ``cameo_mcmc.diagnostics`` (and the other modules not
    shadowed by a function of the same name) load on first use, as numpy's subpackages do."""
    if name in _SUBPACKAGES:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "Curiosity", "EpisodeSummary", "MLPPolicy", "load_policy", "load_portfolio", "portfolio", "save_portfolio", "cameo", "SampleResult", "Trajectories", "UtilityEstimator",
    "box_log_prior", "diagnostics", "envs", "models", "tempering", "log_mean_exp_utility", "mcwm", "pseudo_marginal", "rollout",
    "sample", "sample_budget", "__version__",
]
