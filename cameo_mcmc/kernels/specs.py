"""What turns a model into a kernel, in one table (docs/design.md, "Kernel specs").

Each model kernel has a ``KernelSpec``: its name, what it is, the hyperparameters it takes, the
model defaults it reads, whether it is a population kernel (its step moves all chains at once),
its phases and how an env-step budget ends them, and the function that builds it. ``registry``,
``Model.algorithm``, ``cm.cameo``, the CLI's ``--kernel`` choices and ``sample``'s phase
protocol read this table; a kernel name without a spec is refused (``check_registry``).

The two CAMEOs have names of their own: ``cameo-paper`` (the paper's Algorithm 2, one Phi
per chain inside R, a moving target while Phi learns) and ``cameo-novelty`` (a novelty shared
by the chains, annealed off before the retained draws, then exact). ``cameo`` is the model's
CAMEO: ``cameo-novelty`` where the model has novelty defaults (the grids' default preset) or
``curiosity`` names a novelty estimator, ``cameo-paper`` otherwise; a hyperparameter of the
other CAMEO is an error naming it, never a quiet switch.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any, Callable

from . import cameo as paper
from .cameo_model import paper_cameo
from . import novelty_model as novelty
from . import hyperparameters as hp
from .base import ModelAlgorithm, prior_name
from .priors import as_log_prior
from .differential_evolution import DE_HYPERPARAMETERS, differential_evolution
from .langevin import LANGEVIN_HYPERPARAMETERS, langevin
from .mcwm import MCWM_HYPERPARAMETERS, mcwm
from .tempered_model import LADDER_HYPERPARAMETERS, tempered
from .smc_model import MODEL_DEFAULTS as SMC_MODEL_DEFAULTS
from .smc_model import SMC_HYPERPARAMETERS, smc

__all__ = ["KERNELS", "SPECS", "KernelSpec", "build", "cameo", "cameo_variant", "check_registry", "get", "owners",
           "rebuilt", "spec_of", "with_engine"]

# what every model kernel reads from ``model.defaults`` (``hyperparameters.resolve``)
SHARED_DEFAULTS = hp.SHARED


@dataclass(frozen=True)
class KernelSpec:
    """One model kernel.

    Attributes
    ----------
    name : str
        The registry's and the CLI's name (``--kernel NAME``).
    summary : str
        One line: the kernel and its target.
    build : callable
        ``build(model, **hyper) -> ModelAlgorithm``.
    hyperparameters : tuple of str
        The names ``build`` takes (any other is a one-line error naming its owner).
    model_defaults : tuple of str
        The ``model.defaults`` keys it reads when a hyperparameter is not given.
    population : bool
        Its step moves all chains together (``step(keys[chain], states[chain])``).
    phases : tuple of str
        ``("exact",)``; ``("exploration", "exact")`` (the draws before ``explore_steps`` are
        warmup); ``("moving",)`` (a target that moves while a network learns).
    budget : str
        How ``sample_budget`` / ``cameo-mcmc run --budget`` ends the phases.
    end_exploration : callable, optional
        ``end_exploration(states, explore_steps)``: the chains' states moved past the
        exploration (a kernel with that phase), so the same compiled step goes on exact.
    tempers : str, optional
        Parallel tempering's specs: the kernel of every level (its ladder is adapted first by
        ``sampling.ladder_adaptation.sample_tempered``).
    driver : str
        What runs it: ``"sample"`` (chains of MH steps) or ``"sample_smc"`` (populations
        annealed level by level; its ``algorithm`` is a ``kernels.smc_model.SMCAlgorithm``).
    """

    name: str
    summary: str
    build: Callable[..., ModelAlgorithm]
    hyperparameters: tuple[str, ...]
    model_defaults: tuple[str, ...] = SHARED_DEFAULTS
    population: bool = False
    phases: tuple[str, ...] = ("exact",)
    budget: str = "one phase: the chains run until the budget is spent"
    end_exploration: Callable[[Any, int], Any] | None = None
    tempers: str | None = None
    driver: str = "sample"


def _pm(model, **hyper):
    return mcwm(model, **{**hyper, "refresh_current": False})


def _mcwm(model, **hyper):
    return mcwm(model, **{**hyper, "refresh_current": True})


def _pt(base: str):
    return lambda model, **hyper: tempered(model, base, **hyper)


_PM = tuple(k for k in MCWM_HYPERPARAMETERS if k not in hp.REFRESH)
_TEMPERED_PM = tuple(k for k in _PM if k not in hp.CORRELATION + hp.UTILITY + hp.COMMON_RESETS)
_CORRELATED = hp.UTILITY + hp.CORRELATION + hp.COMMON_RESETS  # the correlated kernels' model defaults
_PAPER = paper.CAMEO_HYPERPARAMETERS
_NOVELTY = novelty.NOVELTY_HYPERPARAMETERS


def cameo_variant(model, hyper: dict) -> str:
    """The CAMEO that ``cameo(model, **hyper)`` builds (module docstring).

    Parameters
    ----------
    model : Model
        Novelty defaults (``defaults["novelty"]``) make ``cameo-novelty`` its CAMEO.
    hyper : dict
        The hyperparameters given (``curiosity`` chooses).

    Returns
    -------
    str
        ``"cameo-novelty"`` or ``"cameo-paper"``.
    """
    return "cameo-novelty" if novelty.uses_novelty(model, hyper) else "cameo-paper"


def cameo(model, **hyper: Any) -> ModelAlgorithm:
    """The model's CAMEO (``cameo-novelty`` or ``cameo-paper``, module docstring) as a
    ``SamplingAlgorithm`` over flat theta.

    Parameters
    ----------
    model : Model
        A model of ``cameo_mcmc.models`` or one's own; its ``defaults`` fill what is not given.
    **hyper
        The chosen CAMEO's hyperparameters (``SPECS["cameo-paper"]`` or
        ``SPECS["cameo-novelty"]``; ``curiosity`` set to a novelty estimator's name chooses
        ``cameo-novelty``, to a ``Curiosity`` or None the paper's).

    Returns
    -------
    ModelAlgorithm
        ``cameo-novelty`` is a population kernel (``kernels.novelty_cameo``), ``cameo-paper``
        a per-chain one (``kernels.cameo``).
    """
    if "curiosity" not in hyper and "novelty" in model.defaults:
        stray = sorted(k for k in hyper if k in _PAPER and k not in _NOVELTY)
        if stray:
            raise ValueError(
                f"{', '.join(stray)}: hyperparameter(s) of the paper's CAMEO ('cameo-paper'), and "
                f"{getattr(model, 'name', 'this model')}'s CAMEO is the shared-novelty one ('cameo-novelty'): "
                f"build the paper's with model.algorithm('cameo-paper', ...) or pass curiosity=cm.Curiosity()")
    return SPECS[cameo_variant(model, hyper)].build(model, **hyper)


SPECS: dict[str, KernelSpec] = {s.name: s for s in (
    KernelSpec("cameo", "the model's CAMEO: cameo-novelty on the grids' default preset, else cameo-paper",
               cameo, tuple(dict.fromkeys(_PAPER + _NOVELTY)),
               SHARED_DEFAULTS + ("novelty",) + hp.CURIOSITY[:1] + hp.REFRESH + hp.UTILITY,
               phases=("exploration", "exact"),
               budget="as the CAMEO it resolves to"),
    KernelSpec("cameo-paper", "the paper's Algorithm 2: R = mu G + lambda L with one curiosity network Phi "
               "per chain; the target moves while Phi learns (freeze_after fixes it)",
               paper_cameo, _PAPER, SHARED_DEFAULTS + hp.CURIOSITY[:1] + hp.REFRESH,
               phases=("moving",)),
    KernelSpec("cameo-novelty", "CAMEO with a novelty bonus shared by the chains, annealed to 0 by explore_steps; "
               "from then on the exact pseudo-marginal chain of p(theta) E[exp(G / T)]",
               novelty.novelty_cameo, _NOVELTY, SHARED_DEFAULTS + ("novelty",) + hp.UTILITY, population=True,
               phases=("exploration", "exact"),
               budget="the exploration takes the model's share of the budget "
                      "(defaults explore_steps / num_steps), then the exact chain the rest",
               end_exploration=novelty.end_exploration),
    KernelSpec("mcwm", "Monte-Carlo-within-Metropolis, the paper's Algorithm 1 (2N episodes a step; "
               "not exact for p(theta) E[exp(G / T)])", _mcwm, _PM, SHARED_DEFAULTS + hp.UTILITY),
    KernelSpec("pm", "exact pseudo-marginal MH on p(theta) E[exp(G / T)] (N episodes a step); "
               "correlation= gives the correlated kernel", _pm, _PM,
               SHARED_DEFAULTS + _CORRELATED),
    KernelSpec("pt-pm", "non-reversible parallel tempering over exact pseudo-marginal levels",
               _pt("pm"), _TEMPERED_PM + LADDER_HYPERPARAMETERS, tempers="pm"),
    KernelSpec("pt-mcwm", "non-reversible parallel tempering over MCwM levels",
               _pt("mcwm"), _TEMPERED_PM + LADDER_HYPERPARAMETERS, tempers="mcwm"),
    KernelSpec("pt-cameo", "non-reversible parallel tempering over the paper's CAMEO levels",
               _pt("cameo"), _PAPER + LADDER_HYPERPARAMETERS, SHARED_DEFAULTS + hp.CURIOSITY[:1] + hp.REFRESH,
               phases=("moving",), tempers="cameo"),
    KernelSpec("de", "exact pseudo-marginal chains with differential-evolution population moves",
               differential_evolution, DE_HYPERPARAMETERS, SHARED_DEFAULTS + hp.UTILITY, population=True),
    KernelSpec("langevin", "exact pseudo-marginal chains proposing along the episodes' likelihood-ratio gradient",
               langevin, LANGEVIN_HYPERPARAMETERS, SHARED_DEFAULTS + _CORRELATED),
    KernelSpec("smc", "adaptive tempered SMC: populations of particles (theta, the episodes' noise) annealed "
               "from q0 to p(theta) E[U_hat] at the target's T and N (run by sample_smc; the populations are "
               "the chains, their final particles the draws)", smc, SMC_HYPERPARAMETERS,
               SMC_MODEL_DEFAULTS + hp.PRIOR + ("smc",),
               budget="levels until lambda = 1, then final_moves: the budget is what the run used",
               driver="sample_smc"),
)}


KERNELS = tuple(SPECS)  # the model kernels by name (Model.algorithm, cameo-mcmc run --kernel)


def check_registry(names=KERNELS) -> None:
    """Every registered kernel name has a spec.

    A kernel name given without one would build nothing the CLI, ``sample`` and the
    docs could describe; the module runs this at import.

    Parameters
    ----------
    names : iterable of str
        The registered names (``KERNELS``, the table's own).

    Returns
    -------
    None
        Raises ``RuntimeError`` naming the kernels without a spec.
    """
    missing = [n for n in names if n not in SPECS]
    if missing:
        raise RuntimeError(f"kernel(s) {missing} are registered without a KernelSpec in kernels.specs.SPECS")


def get(name: str) -> KernelSpec:
    """The spec of a kernel name.

    Parameters
    ----------
    name : str
        A key of ``SPECS``.

    Returns
    -------
    KernelSpec
        An unknown name is one line with the names there are (and the nearest).
    """
    if isinstance(name, str) and name in SPECS:
        return SPECS[name]
    near = difflib.get_close_matches(str(name), list(SPECS), n=1)
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    raise ValueError(f"kernel must be one of {tuple(SPECS)}, got {name!r}{hint}")


def build(model, kernel: str, **hyper: Any) -> ModelAlgorithm:
    """A kernel on a model, from its spec (``SPECS[kernel].build``): what ``Model.algorithm`` calls.

    Parameters
    ----------
    model : Model
        Its ``defaults`` fill what is not given.
    kernel : str
        ``"cameo"`` (the model's CAMEO), ``"cameo-paper"`` (Algorithm 2), ``"cameo-novelty"``
        (the shared novelty, annealed), ``"mcwm"`` (Algorithm 1), ``"pm"`` (exact
        pseudo-marginal), parallel tempering ``"pt-pm"``, ``"pt-mcwm"``, ``"pt-cameo"``,
        ``"de"`` (differential evolution moves) or ``"langevin"``; an unknown name is one line
        naming the choices.
    **hyper
        The kernel's hyperparameters (its spec's); another kernel's is a one-line error
        naming its owner.

    Returns
    -------
    ModelAlgorithm
    """
    return get(kernel).build(model, **hyper)


def owners(hyperparameter: str, but: str | None = None) -> list[str]:
    """The kernels that take a hyperparameter, for an error's fix.

    Parameters
    ----------
    hyperparameter : str
        Its name.
    but : str, optional
        A kernel to leave out (the one refusing it).

    Returns
    -------
    list of str
        Spec names (``cameo``, the dispatcher, never listed).
    """
    return [s.name for s in SPECS.values() if hyperparameter in s.hyperparameters and s.name not in (but, "cameo")]


def with_engine(algorithm: Any, engine: str | None) -> Any:
    """The same kernel on another episode engine (``sample(..., engine=...)``).

    Rebuilt by its spec from the hyperparameters it recorded, ``engine`` replaced (the CAMEO
    with a shared novelty keeps a fitted exploration fitted). None, or the engine it already
    runs, returns it as it is.

    Parameters
    ----------
    algorithm : ModelAlgorithm
        Built on a model by a spec (``model.algorithm(NAME)``, ``cm.pm``, ...).
    engine : str or None
        ``"auto"``, ``"lockstep"``, ``"pool"`` or ``"pool:S"`` (``episodes.engines``).

    Returns
    -------
    ModelAlgorithm
        A kernel built without a model, or one without the option, is a one-line error.
    """
    if engine is None:
        return algorithm
    spec = spec_of(algorithm)
    if spec is None or getattr(algorithm, "model", None) is None:
        raise ValueError("engine= is an option of a kernel built on a model (model.algorithm(NAME, engine=...)); "
                         "this one was built without one: build its estimator with the engine instead")
    if "engine" not in spec.hyperparameters:
        raise ValueError(f"engine= is not an option of {spec.name} (it is one of {', '.join(owners('engine'))})")
    again = rebuilt(algorithm, engine=engine)
    return algorithm if again.hyperparameters.get("engine") == algorithm.hyperparameters.get("engine") else again


def rebuilt(algorithm: Any, **changes: Any) -> ModelAlgorithm:
    """A kernel built again by its spec, ``changes`` in place of its own hyperparameters and the
    others as it recorded them (what ``with_engine`` and ``sampling.phases`` rebuild with).

    Parameters
    ----------
    algorithm : ModelAlgorithm
        Built on a model by a spec.
    **changes
        Hyperparameters of its spec.

    Returns
    -------
    ModelAlgorithm
        The same request gives the same object (its compiled programs are reused). A prior
        given as an object (not a spec string such as ``"normal:1"``) cannot be rebuilt from the
        record: a one-line error saying to build the kernel with ``changes`` given.
    """
    key = (algorithm.init, algorithm.step, tuple(sorted(changes.items())))
    if key not in _REBUILT:
        if len(_REBUILT) > 32:
            _REBUILT.clear()
        _REBUILT[key] = _build_again(algorithm, changes)
    return _REBUILT[key]


_REBUILT: dict = {}


def _build_again(algorithm: Any, changes: dict) -> ModelAlgorithm:
    spec, model = spec_of(algorithm), algorithm.model
    h = dict(algorithm.hyperparameters)
    prior = h.pop("prior", None)
    if prior is not None and not _is_spec(prior):  # a function or distribution is recorded by its repr
        raise ValueError(f"{spec.name} cannot be rebuilt with {sorted(changes)} from its record: its prior is not a "
                         f"spec string; build it with them given ({spec.name}(model, ..., prior=...))")
    keep = {k: v for k, v in h.items() if k in spec.hyperparameters and k not in changes}
    if not h.get("explore_steps_given", True) and "explore_steps" not in changes:
        keep.pop("explore_steps", None)  # the model's fraction of the run's steps, fitted again by sample
    if prior is not None and prior != prior_name(model.prior):
        keep["prior"] = prior
    return spec.build(model, **keep, **changes)


def _is_spec(prior: Any) -> bool:
    """A prior recorded as a spec string (``"normal:1"``), not a function's or distribution's repr."""
    try:
        as_log_prior(prior)
    except ValueError:
        return False
    return isinstance(prior, str)


def spec_of(algorithm: Any) -> KernelSpec | None:
    """The spec of a built kernel.

    Parameters
    ----------
    algorithm : ModelAlgorithm or SamplingAlgorithm
        Built by a spec (it has a ``kernel_name``) or without a model.

    Returns
    -------
    KernelSpec or None
        None for a kernel built without a model.
    """
    name = getattr(algorithm, "kernel_name", None)  # each kernel is recorded under its own name
    return SPECS.get(name) if isinstance(name, str) else None


check_registry()
for _name in {k for s in SPECS.values() for k in s.hyperparameters}:
    hp.OWNERS[_name] = tuple(owners(_name))
