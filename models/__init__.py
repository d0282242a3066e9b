"""The paper's four problems, ready to sample: ``cameo_mcmc.models.get(name)``.

Defaults (``model.defaults``) are the kernels' hyperparameters:
``sigma`` (sigma_p: the scale of theta_0 ~ N(0, sigma_p^2 I) and of the random-walk
proposal theta' ~ N(theta, sigma_p^2 I), as in the paper), ``num_episodes`` N (20, the
paper's), ``temperature`` T of U = exp(R / T), ``gamma``, ``num_steps`` K (200 for cartpole
and 500 for acrobot, the paper's), and for CAMEO ``mu``.

How the defaults were chosen (``python benchmarks/tune_defaults.py MODEL ...``, 2-core CPU,
final policies scored on 100 fresh episodes each; "solved" is the fraction of chains whose
final policy solves the task):

- cartpole, MCwM, 16 chains x 200 steps: every (sigma, T) in {0.25, 0.35, 0.5} x
  {0.5, 1, 2} ended with mean returns 260-362 and 12-31 % solved; acceptance falls from
  0.25 (sigma 0.25) to 0.11 (sigma 0.5); T = 10 or 30 were clearly worse (8 chains: 74-239).
  Default sigma = 0.35, T = 1.
- acrobot, MCwM, 8 chains x 500 steps: sigma = 0.5, T = 1 gave mean return -88 and
  8/8 chains solved (sigma 0.25: -94, 7/8; T = 3 or 10: -96 to -126, 3-6/8). Default
  sigma = 0.5, T = 1.
- gridworld, 4 chains x 500 steps, sigma = 0.5: observations as scaled (row, col)
  ("coords") beat one-hot cells for both kernels (MCwM final return -3.1 vs -4.8, 1/4 vs
  0/4 chains solved; CAMEO mu = 0.2: 26 % vs 9 % of retained policies solved). CAMEO with
  mu = 0.5, T = 1: final return 1.9, 37 % of retained policies solved (mu = 0.2: 26 %,
  mu = 0.8: 19 %); T = 5 makes curiosity win and the policies wander (return -49).
  Default obs = "coords", mu = 0.5, T = 1.
- cliff, same settings (before the presets): neither kernel reached the goal within 500
  steps (MCwM final return -40, CAMEO mu = 0.2/0.5: -22/-29; one-hot cells: -12 to -31).

Presets (``models.get(name, preset=...)``): ``"paper"`` is the paper as DESIGN.md reads it
(box prior, R = mu G + (1 - mu) L with the per-step-mean L, terminal pit, one-hot cells,
refreshed estimates); ``"default"`` is what the reproduction study found to work. On the
grids the default differs in four ingredients, each an option with tested semantics:
``pit="restart"``, ``prior="flat"``, coords observations and the exact pseudo-marginal
kernel (``defaults["kernel"] = "pm"``: ``cameo-mcmc run cliff`` runs it); CAMEO, when asked
for, runs with mu = 1 and ``curiosity_weight=1`` on the standardised L (G keeps its
temperature), exact (``refresh_current=False``), K = 8000. On cartpole the default prior is
flat. Evidence (tuning seeds 0-3); the figures on seeds not tuned on are the study's,
``docs/reproduction.md`` (seed 2026, rerun after the key streams changed): cliff exact PM
3/8 solved, CAMEO 1/8, MCwM 1/8, pt-pm 8/8 (exact PM at its budget and T = 0.5: 6/8);
gridworld exact PM, CAMEO and MCwM 7/8 each; the paper presets 0-2/8.

- ``cameo-mcmc reproduce --seed 0 --models cliff gridworld`` (``docs/tuning-seed0.txt``;
  8 chains per row, 4M env steps per cliff chain, capped at 6000 MH steps): cliff, final policy solved in mean for
  0/8 chains under both paper presets (every chain on the one-move suicide, return -10, or
  near it); MCwM with the default preset 0/8 (all on the -100 plateau); exact PM 3/8;
  CAMEO (lambda = 1, standardised L) 1/8, with the per-step-mean L 1/8, sum 1/8,
  lambda = 3 1/8, mu = 0.5 mixing 2/8, refreshed current 0/8, terminal pit 0/8; box prior
  0/8, box:5 0/8, normal:5 0/8. Gridworld: MCwM and CAMEO with the default preset 8/8,
  both paper presets 0/8.
- Probes (``python benchmarks/grid_probes.py sweep SPEC.json``; 8 chains x 2000-6000
  steps, seeds 1 and 2, cliff): exact PM flat restart 3/8 and 1/8 solved; CAMEO lambda = 1
  standardised 3/8 and 1/8; terminal pit 0/8 (all at -10); T = 2, 3 no better; T = 20, 50:
  0/8 (all chains on the -100 plateau); sigma 0.25 or 1.0 no better; N = 5, 100, 400 no
  better; box:3, box:5, normal:2/3/5 priors: 0-2/8 (no plateau, but sticky exact chains,
  acceptance 0.04-0.2, stochastic policies at -5 to -40); a proposal mixture with 10 % jumps
  of sd 3 (a one-off probe, not in the package): 4/8 and 1/8, as without it.
  Why chains fail: a chain whose policy learns to stay at the start (return -100 exactly,
  no noise) sits on a plateau where every neighbour is as good, and with the flat prior its
  norm diffuses (|theta| 4 -> 30 in 50 steps, ``grid_probes.py plateau``), so sigma = 0.5
  proposals stop changing its behaviour; about half the chains fall there in their first
  50 steps. Chains that escape it end on a deterministic path: the edge (return -2,
  solved) or a safe row (-4, -6).
- K for the grids' default kernel (``grid_probes.py long``: exact PM, cliff, seeds 1-3,
  8 chains each, final policy at step K on 100 episodes): K = 2000, 4000, 8000, 16000
  solved 6, 8, 10, 10 of 24 chains (chains do leave the plateau now and then); K = 8000
  keeps ``cameo-mcmc run cliff`` near a minute with the MCwM comparison and the report (55 s here).
- cartpole (seeds 1, 2, 8 chains, K = 200, MCwM): box prior 1/8 solved, flat 3/8 and 2/8;
  T = 5, 25, 100 worse; exact PM no better.
- Parallel tempering on the grids (``defaults["tempering"]``, ``--kernel pt-pm``;
  ``python benchmarks/tempering_probe.py pt REF K STEPS T [POWER]``, cliff, 8 chains, tuning
  seeds 1 and 2, 2000 steps after 3 adaptation rounds unless said, ~50M env steps a chain):
  T = 1: no reference (flat prior, beta_1 = 1e-3), K = 8: 6 and 4 solved (4000 steps: 6, 6;
  the flat prior lets every level's |theta| grow, so even the hot levels freeze on a
  deterministic policy); N(0, 1) reference from beta_1 = 0: K = 8 6 and 5, K = 12 7 and 6,
  K = 16 4 and 4; N(0, 2): 4 and 6; prior normal:3 at every level: 1 and 0 (the target
  itself then prefers stochastic policies). T = 0.5 (a sharper target; the baselines are
  run at the same T): N(0, 1), K = 12: 7 and 7; no reference: 8 and 5; single-temperature
  exact PM at T = 0.5 with the same env steps: 3 (seed 1). Reference power 2 (the reference
  fading as (1 - beta)^2): 6 (seed 1). Default: N(0, 1) reference, K = 12, T = 0.5, power 1.
  The swap rate of the top pair stays near 0 (the cold replica's |theta| grows under the
  flat prior and the reference prices it at the next level): the cold chain gains from the
  ladder through rare swaps; the study's figures are in ``docs/tempering-cliff.txt``.

``solved(returns)``: the mean undiscounted return of evaluation episodes reaches
gymnasium's threshold (CartPole-v1 475, Acrobot-v1 -100) or, on the grids, the optimal
return less one move (shortest path found by breadth-first search).
"""

from __future__ import annotations

from typing import Any

from cameo_mcmc import envs
from cameo_mcmc.episodes.policy import MLPPolicy

from .model import Model, grid_optimal_return

NAMES = ("cartpole", "acrobot", "cliff", "gridworld")
PRESETS = ("default", "paper")

# Hyperparameters shared by the four problems unless overridden below.
_COMMON = dict(num_episodes=20, gamma=1.0, mu=0.5)

_DEFAULTS = {
    "cartpole": dict(sigma=0.35, temperature=1.0, num_steps=200),
    "acrobot": dict(sigma=0.5, temperature=1.0, num_steps=500),
    "cliff": dict(sigma=0.5, temperature=1.0, num_steps=500),
    "gridworld": dict(sigma=0.5, temperature=1.0, num_steps=500),
}
_GRID_OBS = "coords"

# preset="paper": the paper as we read it (DESIGN.md section 5): box prior, R = mu G +
# (1 - mu) L with the per-step-mean L, the terminal pit, the paper's K, one-hot cells
# (its state space is the cell index), refreshed current estimates (Algorithms 1 and 2).
_PAPER = {
    "cliff": dict(env=dict(obs="onehot", pit="terminal"), prior="box"),
    "gridworld": dict(env=dict(obs="onehot", pit="terminal"), prior="box"),
}

# preset="default" on the grids: what the reproduction study (docs/reproduction.md) found
# to work; each difference from the paper is an option with tested semantics.
_GRID_DEFAULT = dict(
    env=dict(obs=_GRID_OBS, pit="restart"),
    prior="flat",
    defaults=dict(kernel="pm", num_steps=8000, mu=1.0, curiosity_weight=1.0, refresh_current=False,
                  curiosity=dict(aggregation="standardised"),
                  # --kernel pt-*: 12 levels from a N(0, 1) reference (beta_1 = 0) to the
                  # T = 0.5 target, 2000 steps after 3 adaptation rounds (tempering.sample_tempered).
                  tempering=dict(num_levels=12, reference="normal:1", num_steps=2000, rounds=3,
                                 temperature=0.5)),
)

# preset="default" on cartpole: the box prior held the balancing policies back (tuning
# seeds 1-2, 8 chains x K = 200, MCwM: box 1/8 solved, flat 3/8 and 2/8).
_CONTROL_DEFAULT = {"cartpole": dict(prior="flat")}

_THRESHOLDS = {"cartpole": 475.0, "acrobot": -100.0}


def get(name: str, *, preset: str = "default", prior: Any = None,
        hidden: tuple[int, ...] = (8,), **env_kwargs: Any) -> Model:
    """One of ``NAMES``. ``preset``: ``"default"`` (the measured best; on cartpole and
    acrobot it is the paper's) or ``"paper"`` (the paper's setting as we read it).
    ``prior``: ``"box"`` (the paper's), ``"box:WIDTH"``, ``"normal:SCALE"``, ``"flat"``, a
    numpyro distribution or a callable (default: the preset's); ``env_kwargs`` go to
    ``envs.make`` (e.g. ``obs="coords"``, ``pit="restart"``) over the preset's."""
    if name not in NAMES:
        raise ValueError(f"name must be one of {NAMES}, got {name!r}")
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {PRESETS}, got {preset!r}")
    spec: dict = {}
    if name in ("cliff", "gridworld"):
        spec = _PAPER[name] if preset == "paper" else _GRID_DEFAULT
    elif preset == "default":
        spec = _CONTROL_DEFAULT.get(name, {})
    preset_env = dict(spec.get("env", {}))
    if env_kwargs.get("rewards") == "gymnasium":
        preset_env.pop("pit", None)  # CliffWalking-v1 has its own rule; a user's pit is still checked
    env_kwargs = {**preset_env, **env_kwargs}
    if prior is None:
        prior = spec.get("prior", "box")
    env = envs.make(name, **env_kwargs)
    defaults = {**_COMMON, **_DEFAULTS[name], **spec.get("defaults", {})}
    policy = MLPPolicy.for_env(env, hidden=hidden, init_scale=defaults["sigma"])
    if name in _THRESHOLDS:
        threshold = _THRESHOLDS[name]
    else:
        threshold = grid_optimal_return(env) + env.move_reward  # within one move of optimal
    options = dict(env_kwargs, preset=preset)
    if tuple(hidden) != (8,):
        options["hidden"] = [int(h) for h in hidden]
    if isinstance(prior, str):
        options["prior"] = prior
    model = Model(name=name, env=env, policy=policy, prior=prior, defaults=defaults,
                  solved_threshold=float(threshold), options=options)
    model.log_prior  # validate the prior now, not inside a trace
    return model


__all__ = ["Model", "NAMES", "PRESETS", "get", "grid_optimal_return"]
