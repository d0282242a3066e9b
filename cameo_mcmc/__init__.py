"""cameo-mcmc: sample many optimal RL policies with Metropolis-Hastings (CAMEO, EUSIPCO 2022).

The layers (``docs/design.md``): ``envs`` -> ``episodes`` -> ``kernels`` -> ``sampling`` (the
core) -> ``models`` -> ``diagnostics`` -> ``portfolio`` -> ``cli`` and ``study``. This module
is the public facade over all of them.
"""

import importlib

from . import envs, tempering
from .episodes.curiosity import Curiosity
from .episodes.estimators import EpisodeSummary, UtilityEstimator, log_mean_exp_utility
from .episodes.gaussian_policy import GaussianPolicy
from .episodes.network_policy import NetworkPolicy
from .episodes.policy import MLPPolicy, Policy
from .episodes.rollout import Trajectories, rollout
from .kernels.base import KernelInfo, ModelAlgorithm, PopulationAlgorithm
from .kernels.specs import cameo
from .kernels.differential_evolution import differential_evolution
from .kernels.langevin import as_top_level_api as pseudo_marginal_langevin
from .kernels.langevin import langevin
from .kernels.mcwm import mcwm
from .kernels.priors import box_log_prior
from .kernels.pseudo_marginal import as_top_level_api as pseudo_marginal
from .kernels.smc_model import smc
from .sampling.budget import sample_budget
from .sampling.driver import sample
from .sampling.smc_driver import SMCResult, sample_smc
from .sampling.result import SampleResult

__version__ = "0.1.0"

_LAZY = ("models", "diagnostics", "study")
_PORTFOLIO = ("portfolio", "load_policy", "load_portfolio", "save_portfolio")


def __getattr__(name: str):
    """``models``, ``diagnostics`` and ``study`` (and the portfolio, which needs the first
    two) load on first use, as numpy's subpackages do: importing the sampler does not
    import ArviZ's reports."""
    if name in _LAZY:
        return importlib.import_module(f"{__name__}.{name}")
    if name in _PORTFOLIO:
        module = importlib.import_module(f"{__name__}.portfolios")
        return getattr(module, {"load_portfolio": "load", "save_portfolio": "save"}.get(name, name))
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Curiosity", "EpisodeSummary", "GaussianPolicy", "KernelInfo", "MLPPolicy", "ModelAlgorithm",
    "PopulationAlgorithm", "NetworkPolicy", "Policy", "SampleResult", "Trajectories",
    "UtilityEstimator", "box_log_prior", "cameo", "differential_evolution", "diagnostics", "envs", "langevin",
    "load_policy", "load_portfolio", "log_mean_exp_utility", "mcwm", "models", "portfolio", "pseudo_marginal",
    "pseudo_marginal_langevin", "rollout", "sample",
    "sample_budget", "sample_smc", "save_portfolio", "smc", "SMCResult", "study", "tempering", "__version__",
]
