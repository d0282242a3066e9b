"""The kernels' hyperparameters a user sets from the command line, one row each (docs/design.md,
"Kernel specs").

An ``Option`` names the hyperparameter it sets (a name some ``SPECS`` entry takes, or the CLI's
ladder adaptation for the kernels with a ladder), its type and its help. The CLI's flags, the list
of them a run records (``names``), the flag's spelling in an error (``flag_of``) and which
kernels a flag is for (written in front of its help, from ``specs.owners``) are derived from this
table and ``SPECS``: a kernel that stops taking a hyperparameter takes the flag with it
(``tests/kernels/test_specs.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..episodes.curiosity import AGGREGATIONS
from ..episodes.estimators import UTILITIES
from ..episodes.novelty import KINDS as NOVELTY_KINDS
from . import specs
from .cameo import EVALUATIONS
from .tempered_model import LADDER_HYPERPARAMETERS

__all__ = ["LADDER", "OPTIONS", "Option", "argparse_kwargs", "check_options", "flag_of", "for_kernels", "names"]

LADDER = "ladder"  # the CLI's ladder adaptation (sample_tempered), for the kernels that take num_levels


@dataclass(frozen=True)
class Option:
    """One command-line hyperparameter.

    Attributes
    ----------
    name : str
        The argparse ``dest`` and the name a run records.
    help : str
        What it does (the kernels it is for are written in front, ``for_kernels``).
    type : type, optional
        ``float``, ``int`` or ``str`` (None with ``const``).
    choices : tuple, optional
    const : Any, optional
        A switch: the flag stores this value.
    flag : str, optional
        Its spelling without ``--`` (default: ``name`` with dashes).
    metavar : str, optional
    sets : str, optional
        The hyperparameter it sets where that is not ``name`` (``curiosity_bins`` is an option of
        ``curiosity_options``); ``LADDER`` for the ladder adaptation's.
    like : str, optional
        A hyperparameter whose kernels it is for, where they are fewer than ``sets``'s
        (``aggregation`` is the paper's Phi's, not every curiosity's).
    """

    name: str
    help: str
    type: type | None = None
    choices: tuple | None = None
    const: Any = None
    flag: str | None = None
    metavar: str | None = None
    sets: str | None = None
    like: str | None = None

    @property
    def hyperparameter(self) -> str:
        return self.sets or self.name


OPTIONS: tuple[Option, ...] = (
    Option("sigma", "proposal scale sigma_p", float),
    Option("temperature", "T in exp(R / T)", float),
    Option("num_episodes", "N", int),
    Option("gamma", "discount factor", float),
    Option("mu", "weight of the extrinsic return", float),
    Option("evaluation", "how the proposal is scored", str, EVALUATIONS),
    Option("freeze_after", "stop training the curiosity network after this step", int),
    Option("curiosity_weight", "lambda in R = mu G + lambda L (default: the preset's; paper: 1 - mu)", float),
    Option("aggregation", "the paper's per-chain Phi (selects it): how Phi's per-step errors make L", str,
           AGGREGATIONS, sets="curiosity", like="freeze_after"),
    Option("curiosity", "the novelty estimator shared by the chains (counts of visited cells or SimHash keys, "
           "random network distillation, the paper's forward Phi; default: the model's)", str, NOVELTY_KINDS),
    Option("curiosity_bins", "counts: key the states by a grid of this many cells per dimension over the "
           "observation box (low-dimensional bounded observations, e.g. MountainCar)", int,
           sets="curiosity_options"),
    Option("curiosity_bits", "counts: key the states by SimHash with this many bits (default 12)", int,
           sets="curiosity_options"),
    Option("explore_steps", "the exploration phase; the curiosity weight is 0 from this step on and the draws "
           "after it are the retained ones (default: the model's fraction of --steps)", int),
    Option("anneal_steps", "the weight falls linearly to 0 over the exploration phase's last this many steps "
           "(default: the model's; 0 is a step down)", int),
    Option("shared", "one novelty estimator per chain (default: one shared by the chains)", const=False,
           flag="per-chain-curiosity"),
    Option("engine", "what runs the episodes (the same episodes from each): auto (the default: the slot pool "
           "where episodes end at different times and a step is not a table lookup), lockstep, pool", str,
           metavar="{auto,lockstep,pool,pool:SLOTS}"),
    Option("correlation", "rho in [0, 1) of the correlated pseudo-marginal kernel (episodes' action uniforms "
           "moved by Crank-Nicolson; default: uncorrelated)", float),
    Option("common_resets", "with --correlation: the episodes' resets come from the correlated noise too "
           "(default: the model's; fresh resets)", const=True),
    Option("max_drift", "the largest norm of the whitened drift (default 1)", float),
    Option("num_particles", "particles per population (default 128; --chains is the number of populations)",
           int, flag="particles"),
    Option("target_ess", "the share in (0, 1) of the ESS each level keeps (default 0.9)", float),
    Option("num_moves", "pseudo-marginal moves per level (default 5)", int, flag="moves"),
    Option("utility", "U_N = mean of exp(G_i / T) (mean-exp, the paper's) or exp of the mean return over T "
           "(exp-mean, another target; default: the model's)", str, UTILITIES),
    Option("num_levels", "number of temperature levels (default: the model's)", int, flag="levels"),
    Option("reference", "proper reference q at the hot end, e.g. normal:1, or none (default: the model's)", str),
    Option("rounds", "preliminary rounds that adapt the ladder (default: the model's)", int,
           flag="adapt-rounds", sets=LADDER),
    Option("level_acceptance", "also adapt each level's proposal scale in those rounds toward this local-move "
           "acceptance, e.g. 0.25; frozen for the retained draws (default: off)", float, sets=LADDER),
)

_BY_NAME = {o.name: o for o in OPTIONS}


def names(ladder: bool | None = None) -> tuple[str, ...]:
    """The options' names.

    Parameters
    ----------
    ladder : bool, optional
        True: those of a ladder's kernels (``num_levels``, ``reference`` and the adaptation's);
        False: the others; None: all.

    Returns
    -------
    tuple of str
    """
    def of_ladder(o: Option) -> bool:
        return o.sets == LADDER or o.name in LADDER_HYPERPARAMETERS

    return tuple(o.name for o in OPTIONS if ladder is None or of_ladder(o) == ladder)


def flag_of(name: str) -> str:
    """The command-line spelling of a name.

    Parameters
    ----------
    name : str
        An option's name (any other: with dashes).

    Returns
    -------
    str
        ``--flag``.
    """
    o = _BY_NAME.get(name)
    return "--" + ((o.flag if o is not None and o.flag else name).replace("_", "-"))


def for_kernels(option: Option) -> tuple[str, ...]:
    """The kernels an option is for.

    Parameters
    ----------
    option : Option

    Returns
    -------
    tuple of str
        Those that take what it sets (``specs.owners``; its ``like``'s where given; the
        ladder's: those with ``num_levels``).
    """
    target = "num_levels" if option.sets == LADDER else option.like or option.hyperparameter
    return tuple(specs.owners(target))


def argparse_kwargs(option: Option) -> dict:
    """``argparse``'s ``add_argument`` keywords of an option.

    Parameters
    ----------
    option : Option

    Returns
    -------
    dict
        ``dest``, ``default`` None, the type, choices or switch, and the help, which begins with
        the kernels it is for (all of them: nothing).
    """
    whose = for_kernels(option)
    every = [n for n in specs.SPECS if n != "cameo"]
    prefix = "" if len(whose) == len(every) else ", ".join(whose) + ": "
    kw: dict[str, Any] = dict(dest=option.name, default=None, help=prefix + option.help)
    if option.const is not None:
        return {**kw, "action": "store_const", "const": option.const}
    if option.choices is not None:
        kw["choices"] = option.choices
    elif option.type is not None:
        kw["type"] = option.type
    if option.metavar is not None:
        kw["metavar"] = option.metavar
    return kw


def check_options(table: tuple[Option, ...] = OPTIONS) -> None:
    """Every option sets what some kernel takes (``for_kernels`` is not empty) and no two share a
    name or a flag.

    Parameters
    ----------
    table : tuple of Option

    Returns
    -------
    None
        Raises ``RuntimeError`` naming the options at fault.
    """
    orphans = [o.name for o in table if not for_kernels(o)]
    if orphans:
        raise RuntimeError(f"option(s) {orphans} set a hyperparameter no kernel in kernels.specs.SPECS takes")
    spelled = [o.name for o in table] + [o.flag for o in table if o.flag]
    doubled = sorted({n for n in spelled if spelled.count(n) > 1})
    if doubled:
        raise RuntimeError(f"option name(s) or flag(s) {doubled} given twice in kernels.options.OPTIONS")


check_options()
