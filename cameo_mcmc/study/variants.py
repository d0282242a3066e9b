"""The study's rows: each a model preset, a kernel and its options, keyed by an ``id``; the
sizes of a full and a quick run."""

from __future__ import annotations

from dataclasses import dataclass, field

from cameo_mcmc import models
from cameo_mcmc.kernels.hyperparameters import TARGET

GROUPS = ("paper", "default", "ablation", "tempering")


@dataclass(frozen=True)
class Variant:
    """One row of the study: ``kernel`` in ("mcwm", "pm", "cameo") on ``model`` built with
    ``models.get(model, preset=preset, prior=prior, **env)``, kernel options ``hyper``. ``id``
    names the row within its model (what the claims and ``budget_of`` refer to); ``label`` is
    what the tables show."""

    id: str
    label: str
    model: str
    kernel: str
    preset: str = "default"
    prior: str | None = None
    env: dict = field(default_factory=dict)
    hyper: dict = field(default_factory=dict)
    group: str = "paper"
    budget_of: str | None = None  # run at the env-step budget the row of this id spent (same model)

    def build(self):
        model = models.get(self.model, preset=self.preset, prior=self.prior, **self.env)
        return model, model.algorithm(self.kernel, **self.hyper)


@dataclass(frozen=True)
class Sizes:
    seeds: int  # independent chains per variant
    grid_budget: dict  # env steps per chain, per grid
    control_steps: dict  # MH steps of the MCwM claims on cartpole/acrobot (the paper's K)
    eval_episodes: int  # fresh episodes for each final policy
    late_policies: int  # retained policies per chain scored (late half)
    late_episodes: int
    max_steps: int  # MH-step cap on the grids (reported when it binds)
    main_job_runs: int  # independent runs of the README's main job
    main_job_steps: int | None  # None: the model's default K
    tempering_steps: int | None = None  # pt-* rows: MH steps after adaptation (None: the model's)
    tempering_rounds: int | None = None  # ... and adaptation rounds (None: the model's)


FULL = Sizes(seeds=8, grid_budget={"cliff": 4_000_000, "gridworld": 400_000},
             control_steps={"cartpole": 200, "acrobot": 500}, eval_episodes=100,
             late_policies=16, late_episodes=20, max_steps=6000, main_job_runs=8, main_job_steps=None)
QUICK = Sizes(seeds=2, grid_budget={"cliff": 20_000, "gridworld": 10_000},
              control_steps={"cartpole": 10, "acrobot": 10}, eval_episodes=10,
              late_policies=4, late_episodes=5, max_steps=200, main_job_runs=1, main_job_steps=10,
              tempering_steps=5, tempering_rounds=1)

# the ids the claims and the budgets refer to
MCWM_PAPER, MCWM_DEFAULT, CAMEO_PAPER, CAMEO_DEFAULT = "mcwm-paper", "mcwm-default", "cameo-paper", "cameo-default"
PT_PM, PM_AT_PT = "pt-pm", "pm-at-pt-budget"

_LAMBDA_STD = dict(mu=1.0, curiosity_weight=1.0, curiosity=dict(aggregation="standardised"))


def variants(grids: tuple[str, ...] = ("cliff", "gridworld"),
             controls: tuple[str, ...] = ("cartpole", "acrobot")) -> list[Variant]:
    """The study's rows: the paper's setting (MCwM and CAMEO), the default preset, and the
    ablation of the default, one ingredient at a time."""

    out = []
    for c in controls:
        out.append(Variant(MCWM_PAPER, f"{c}: MCwM (paper)", c, "mcwm", preset="paper"))
        default, paper = models.get(c), models.get(c, preset="paper")
        if default.options != paper.options or default.prior != paper.prior:
            # the paper's MCwM (N, T, utility) on the default preset's prior
            same = {k: paper.defaults[k] for k in TARGET[:2]}  # T and N
            out.append(Variant(MCWM_DEFAULT, f"{c}: MCwM (default preset)", c, "mcwm", group="default",
                               hyper={**same, "utility": "mean-exp"}))
        if "kernel" in default.defaults:  # the model's default chain kernel at the paper's env-step budget
            out.append(Variant(default_id(c), default_label(c), c, chain_kernel(c), group="default",
                               budget_of=MCWM_PAPER))
    for g in grids:
        out += [
            Variant(MCWM_PAPER, "MCwM, paper preset", g, "mcwm", preset="paper", group="paper"),
            Variant(CAMEO_PAPER, "CAMEO, paper preset (box, mu=0.5, mean L, terminal pit)", g, "cameo",
                    preset="paper", group="paper"),
            Variant(MCWM_DEFAULT, "MCwM, default preset", g, "mcwm", group="default"),
            Variant("pm-default", "exact PM, default preset (lambda = 0)", g, "pm", group="default"),
            Variant(CAMEO_DEFAULT, DEFAULT_CAMEO, g, "cameo", group="default"),
            Variant("rnd-default", "CAMEO, default preset with shared RND instead of counts (annealed off)", g,
                    "cameo", hyper=dict(curiosity="rnd"), group="default"),
            Variant("phi-default", "CAMEO, the paper's Phi on the default preset (lambda = 1, standardised L)", g, "cameo",
                    hyper=_LAMBDA_STD, group="default"),
            # prior and pit, for the main job's kernel
            Variant("pm-prior-box", "exact PM, prior: box (paper)", g, "pm", prior="box", group="ablation: prior"),
            Variant("pm-prior-box5", "exact PM, prior: box:5 (a wider box)", g, "pm", prior="box:5", group="ablation: prior"),
            Variant("pm-pit-terminal", "exact PM, pit: terminal (ours before)", g, "pm", env=dict(pit="terminal"),
                    group="ablation: pit"),
            # prior
            Variant("phi-prior-box", "prior: box (paper)", g, "cameo", prior="box", hyper=_LAMBDA_STD, group="ablation: prior"),
            Variant("phi-prior-box5", "prior: box:5 (a wider box)", g, "cameo", prior="box:5", hyper=_LAMBDA_STD,
                    group="ablation: prior"),
            Variant("phi-prior-normal5", "prior: normal:5", g, "cameo", prior="normal:5", hyper=_LAMBDA_STD,
                    group="ablation: prior"),
            # curiosity aggregation
            Variant("phi-L-mean", "L: per-step mean (paper)", g, "cameo",
                    hyper={**_LAMBDA_STD, "curiosity": dict(aggregation="mean")},
                    group="ablation: L aggregation"),
            Variant("phi-L-sum", "L: sum over steps", g, "cameo",
                    hyper={**_LAMBDA_STD, "curiosity": dict(aggregation="sum")},
                    group="ablation: L aggregation"),
            # curiosity weight at a fixed extrinsic temperature (mu = 1, T fixed)
            Variant("phi-lambda-3", "lambda = 3", g, "cameo", hyper={**_LAMBDA_STD, "curiosity_weight": 3.0},
                    group="ablation: curiosity weight"),
            Variant("phi-mu-0.5", "mu = 0.5 mixing, R = 0.5 G + 0.5 L (G at T / mu)", g, "cameo",
                    hyper={**_LAMBDA_STD, "mu": 0.5, "curiosity_weight": 0.5}, group="ablation: curiosity weight"),
            # estimator
            Variant("phi-refreshed", "MCwM-style refreshed current (paper)", g, "cameo",
                    hyper={**_LAMBDA_STD, "refresh_current": True},
                    group="ablation: exact PM vs MCwM"),
            # pit
            Variant("phi-pit-terminal", "pit: terminal (ours before)", g, "cameo", env=dict(pit="terminal"), hyper=_LAMBDA_STD,
                    group="ablation: pit"),
            # parallel tempering at its own budget, and the single chains at that budget and T
            Variant(PT_PM, PT_LABEL, g, "pt-pm", group="tempering"),
            Variant(PM_AT_PT, "exact PM, T = 0.5, pt-pm's budget", g, "pm", hyper=dict(temperature=0.5),
                    group="tempering", budget_of=PT_PM),
            Variant("mcwm-at-pt-budget", "MCwM, T = 0.5, pt-pm's budget", g, "mcwm", hyper=dict(temperature=0.5),
                    group="tempering", budget_of=PT_PM),
        ]
    return out


DEFAULT_CAMEO = "CAMEO, default preset (shared counts, annealed off; the main job's kernel)"
PT_LABEL = "pt-pm: NRPT over exact PM (12 levels, N(0, 1) reference, T = 0.5)"


def chain_kernel(name: str) -> str:
    """A control model's default kernel where it runs chains (``cm.sample``), else exact PM: a
    tempered SMC default (acrobot's) is measured by ``benchmarks/smc_study.py`` (docs/smc.md),
    and the study's chains keep the model's chain defaults."""
    from cameo_mcmc.kernels.specs import SPECS

    kernel = models.get(name).defaults["kernel"]
    return kernel if SPECS[kernel].driver == "sample" else "pm"


def default_id(name: str) -> str:
    """The id of a control model's default-kernel row."""
    return f"default-{chain_kernel(name)}"


def default_label(name: str) -> str:
    """The study's row of a control model's default chain kernel, named with its settings."""
    d = models.get(name).defaults
    rho = f", correlation {d['correlation']:g}" if d.get("correlation") is not None else ""
    return (f"{name}: default ({chain_kernel(name)}, {d.get('utility', 'mean-exp')} utility, "
            f"N = {d['num_episodes']}, T = {d['temperature']:g}{rho}; the paper's MCwM budget)")
