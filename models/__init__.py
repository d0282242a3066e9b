"""The paper's four problems, ready to sample: ``cameo_mcmc.models.get(name)``.

Defaults (``model.defaults``) are the kernels' hyperparameters:
``sigma`` (sigma_p: the scale of theta_0 ~ N(0, sigma_p^2 I) and of the random-walk
proposal theta' ~ N(theta, sigma_p^2 I), as in the paper), ``num_episodes`` N (20, the
paper's, but 5 on cartpole and acrobot), ``temperature`` T of U = exp(R / T), ``gamma``, ``num_steps`` K
(the paper's 200 and 500 in the control tasks' paper presets), ``utility`` where it is not
the paper's, and for CAMEO ``mu``.

Presets (``models.get(name, preset=...)``): ``"paper"`` is the paper as we read it (docs/design.md §1)
(box prior, R = mu G + (1 - mu) L with the per-step-mean L, terminal pit, one-hot cells,
refreshed estimates); ``"default"`` is what the reproduction study found to work. On the
grids the default differs in four ingredients, each an option with tested semantics:
``pit="restart"``, the prior (``"normal:10"``, proper: the grids' flat target does not
integrate), coords observations and the kernel: CAMEO with a
visit-count novelty shared by the chains and annealed off after the exploration phase
(``defaults["novelty"]``, ``kernels.novelty_cameo``; ``cameo-mcmc run cliff`` runs it), exact
once the weight is 0, K = 8000. The paper's per-chain Phi, when asked for, runs with mu = 1 and
``curiosity_weight=1`` on the standardised L (G keeps its temperature), exact
(``refresh_current=False``). On cartpole the default prior is
flat and the default kernel the correlated exact pseudo-marginal chain (``correlation=0.9``)
on the exp-mean utility (``utility="exp-mean"``: U = exp(mean return / T), another target,
docs/design.md §1) with N = 5, T = 2 and K = 1000, about the paper's env steps; the paper preset keeps MCwM's N = 20,
T = 1 and K = 200. Acrobot's default is the same chain on the box prior with K = 4000 (the
paper's 3M env steps); its paper preset keeps N = 20, T = 1, K = 500. The defaults are the
model's, shared by every kernel built on it
(``cm.mcwm(models.get("cartpole"))`` also runs at N = 5, T = 2 on exp-mean).

How each default was measured, with the commands: ``docs/tuning.md``.

``solved(returns)``: the mean undiscounted return of evaluation episodes reaches
gymnasium's threshold (CartPole-v1 475, Acrobot-v1 -100) or, on the grids, the optimal
return less one move (shortest path found by breadth-first search).
"""

from __future__ import annotations

from typing import Any

from cameo_mcmc import envs
from cameo_mcmc.episodes.gaussian_policy import default_policy
from cameo_mcmc.episodes.policy import MLPPolicy, Policy, check_fits

from .model import Model, grid_optimal_return

NAMES = ("cartpole", "acrobot", "cliff", "gridworld")  # the paper's four
CONTINUOUS = ("pendulum", "mountaincar-continuous")  # continuous control (Pendulum-v1, MountainCarContinuous-v0)
ALL_NAMES = NAMES + CONTINUOUS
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

# preset="paper": the paper as we read it (docs/design.md §1): box prior, R = mu G +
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
    defaults=dict(kernel="cameo", num_steps=8000, mu=1.0, curiosity_weight=1.0, refresh_current=False,
                  curiosity=dict(aggregation="standardised"),
                  # CAMEO (cameo(model), the default kernel): one visit-count novelty shared by the
                  # chains, weight w = 10 for the first quarter of the run, then 0: the exact chain
                  # (kernels.novelty_cameo). The paper's per-chain Phi (mu, curiosity_weight and
                  # curiosity above) runs when curiosity=Curiosity(...) or one of its options is given.
                  novelty=dict(curiosity="counts", curiosity_weight=10.0, explore_steps=2000, anneal_steps=0),
                  # --kernel pt-*: 12 levels from a N(0, 1) reference (beta_1 = 0) to the
                  # T = 0.5 target, 2000 steps after 3 adaptation rounds (tempering.sample_tempered).
                  tempering=dict(num_levels=12, reference="normal:1", num_steps=2000, rounds=3,
                                 temperature=0.5)),
)

# The grids' default priors. The cliff's is proper, N(0, 10^2): under the flat prior its target
# f(theta) ∝ E[exp(G / T)] is bounded below on all of R^D and does not integrate; the chains are
# transient (their norm grows without bound, each policy freezes on its path) and R-hat <= 1.1
# in 3 of 8 seeds; under N(0, 10^2) the norm settles near 75 and R-hat <= 1.1 in 7 of 8, with as
# many chains solved (chosen on seeds 1-4 among 5, 10, 20; reported on 31-38:
# benchmarks/studies/prior_mixing.py, docs/runs/status.md). The gridworld's, the same N(0, 10^2): its
# flat target is improper too (norm 300-340 by the end, growing), and with 8 chains the proper
# one covers >= 6 of the 8 shortest paths in 7 of 8 seeds against 6 of 8, R-hat <= 1.1 in 8
# against 6 (chosen on seeds 1-4 among flat, 5, 10; reported on 31-38: docs/tuning.md).
_GRID_PRIOR = {"cliff": "normal:10", "gridworld": "normal:10"}

# The cliff's main job runs K = 16000 a chain, the first quarter exploring (4000 steps, then 12000
# exact): the shortest run whose chains all reach the goal and agree (R-hat), kept near a minute
# with its comparison; the measurements behind it: docs/runs/status.md, "The cliff's main job".
_GRID_STEPS = {"cliff": 16000}

# preset="default" on cartpole: the flat prior and the correlated exact pseudo-marginal chain
# (rho = 0.9) on the exp-mean utility, N = 5, T = 2, K = 1000 (about the paper's env steps a
# chain); on acrobot the same chain on the box prior with K = 4000. MCwM built on these models
# drops the correlation (it has no stored noise). How each was chosen, and on which seeds:
# docs/tuning.md, "Where the control tasks' defaults come from". Acrobot's default kernel is
# tempered SMC (docs/smc.md): T = 2 with N = 10 episodes grown from 1, an N(0, 10^2) prior (q0),
# 32 particles a population (the CLI's 4 populations: about 8M env steps, within the paper's 12M),
# the starts' Latin hypercube moved with u (resets="common-stratified"). Cartpole's SMC option
# (not its default: one population of 128 fits the paper's env steps, the CLI's 4 do not): the
# same with N = 10, 128 particles and the paper's 5.6M env steps (4 chains') as a population's cap.
_CONTROL_DEFAULT = {
    "cartpole": dict(prior="flat", defaults=dict(kernel="pm", utility="exp-mean", num_episodes=5,
                                                 temperature=2.0, correlation=0.9, num_steps=1000,
                                                 smc=dict(prior="normal:10", initial_episodes=1, num_episodes=10,
                                                          num_particles=128, resets="common-stratified",
                                                          max_env_steps=5_600_000))),
    "acrobot": dict(defaults=dict(kernel="smc", utility="exp-mean", num_episodes=5, temperature=2.0,
                                  correlation=0.9, num_steps=4000,
                                  smc=dict(prior="normal:10", initial_episodes=1, num_episodes=10,
                                           num_particles=32, resets="common-stratified"))),
}

_THRESHOLDS = {"cartpole": 475.0, "acrobot": -100.0}


GYMNAX_PREFIX = envs.GYMNAX_PREFIX
# gymnasium's thresholds for the gymnax ports that have one (Gymnasium's env specs)
# (Pendulum-v1 has none in gymnasium: -200 is ours, the continuous models' own)
GYMNAX_THRESHOLDS = {"CartPole-v1": 475.0, "Acrobot-v1": -100.0, "MountainCar-v0": -110.0,
                     "MountainCarContinuous-v0": 90.0, "Pendulum-v1": -200.0}
# a model of one's own: the exact pseudo-marginal chain, N = 10, a proper prior; sigma (the
# random walk's scale) defaults to generic_sigma(num_params)
_GYMNAX_DEFAULTS = dict(kernel="pm", temperature=10.0, num_episodes=10, gamma=1.0, num_steps=500, mu=0.5)


def generic_sigma(num_params: int) -> float:
    """2.38 / sqrt(d), at most 0.5: the random walk's optimal scale on a d-dimensional standard
    normal (Roberts, Gelman & Gilks 1997), i.e. on the N(0, 1) prior where the returns are flat
    (the plateau a sparse reward starts on); a fixed 0.5 accepts almost nothing beyond d ~ 50."""
    return float(min(0.5, 2.38 / max(int(num_params), 1) ** 0.5))


def custom(env, *, name: str, solved_threshold: float, policy: Policy | None = None, prior: Any = "normal:1",
           options: dict | None = None, **defaults: Any) -> Model:
    """A model of one's own: ``env`` (any of our environments), ``policy`` (an ``MLPPolicy`` or a
    ``NetworkPolicy`` of any JAX network; default: the paper's 1 x 8 MLP with sigma_p =
    ``defaults["sigma"]``), ``prior``, ``solved_threshold`` (the mean
    return of evaluation episodes that solves it) and the kernels' ``defaults`` over a generic
    set (``kernel="pm"``, sigma ``generic_sigma(num_params)``, T = 10, N = 10, gamma 1, K = 500).
    ``options`` are what ``get`` rebuilds it from (a report or a resume)."""
    if not isinstance(env, envs.Environment):
        raise ValueError(f"env must be one of our environments (envs.make, envs.GymnaxEnv.wrap), got {type(env)}")
    d = {**_GYMNAX_DEFAULTS, **defaults}
    threshold = float(solved_threshold)
    if "sigma" not in d:
        d["sigma"] = generic_sigma((policy or default_policy(env)).num_params)
    policy = policy or default_policy(env, init_scale=d["sigma"])
    if not isinstance(policy, Policy):
        raise ValueError(f"policy must be an MLPPolicy, a NetworkPolicy or a GaussianPolicy, got {type(policy).__name__}")
    check_fits(policy, env, name)
    model = Model(name=name, env=env, policy=policy, prior=prior, defaults=d, solved_threshold=threshold,
                  options=dict(options or {}))
    model.log_prior  # validate the prior now, not inside a trace
    return model


def gymnax_model(name: str, *, solved_threshold: float | None = None, prior: Any = "normal:1",
                 **params: Any) -> Model:
    """``"gymnax:NAME"`` as a model: ``envs.make`` of it (``params`` replace its parameters), the
    threshold gymnasium gives the task (``GYMNAX_THRESHOLDS``) unless ``solved_threshold``."""
    env = envs.make(GYMNAX_PREFIX + name, **params)
    threshold = GYMNAX_THRESHOLDS.get(name) if solved_threshold is None else solved_threshold
    if threshold is None:
        raise ValueError(f"gymnax {name} has no known solved threshold: give solved_threshold "
                         f"(--solved-threshold); known: {', '.join(GYMNAX_THRESHOLDS)}")
    options = dict(params, solved_threshold=float(threshold))
    if isinstance(prior, str):
        options["prior"] = prior
    return custom(env, name=GYMNAX_PREFIX + name, solved_threshold=threshold, prior=prior, options=options)


# Continuous control (docs/continuous.md: how each default was measured). The default kernel of
# both is tempered SMC (docs/smc.md): Pendulum's on its own target (``defaults["smc"]``: T = 5,
# N = 20 grown from 5, the stratified starts moved with u, one population within 96M env steps), the
# mountain car's on the chains' (32 particles a population); the chains' kernels read the rest
# (exact PM's and CAMEO's, the defaults before). The policy: the paper's
# 1 x 8 MLP as the mean of a clipped Gaussian over the action box, observations scaled to [-1, 1],
# std 0.2 of the box's half-width, fixed (episodes.gaussian_policy); theta_0 ~ N(0, init_scale^2 I)
# (default: sigma, the random walk's scale).
_CONTINUOUS = {
    "pendulum": dict(threshold=-200.0, prior="normal:1", init_scale=0.3,
                     defaults=dict(kernel="smc", utility="exp-mean", num_episodes=5, temperature=50.0,
                                   correlation=0.9, sigma=0.1, num_steps=12000, gamma=1.0, mu=0.5,
                                   smc=dict(prior="normal:10", temperature=5.0, num_episodes=20,
                                            initial_episodes=5, noise_sd=0.6, final_moves=20,
                                            resets="common-stratified"))),
    "mountaincar-continuous": dict(threshold=90.0, prior="normal:1",
                                   defaults=dict(kernel="smc", num_episodes=5, temperature=1.0, sigma=0.3,
                                                 num_steps=3000, gamma=1.0, mu=1.0, refresh_current=False,
                                                 smc=dict(num_particles=32),
                                                 novelty=dict(curiosity="counts", curiosity_weight=10.0,
                                                              explore_steps=1000, anneal_steps=0,
                                                              curiosity_options=dict(bins=16)))),
}
POLICY_OPTIONS = ("std", "learn_std", "scale_obs")


def continuous_model(name: str, *, preset: str = "default", prior: Any = None, hidden: tuple[int, ...] = (8,),
                     **kwargs: Any) -> Model:
    """One of ``CONTINUOUS``: our JAX port of the gymnasium task (``envs.make(name)``), the clipped
    Gaussian MLP policy (``kwargs`` may hold its ``POLICY_OPTIONS``; the rest go to the env) and
    the measured defaults. There is no paper preset: the paper has no continuous task."""
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {PRESETS}, got {preset!r}")
    if preset == "paper":
        raise ValueError(f"{name} is not one of the paper's tasks: it has the default preset only")
    spec = _CONTINUOUS[name]
    policy_options = {k: kwargs.pop(k) for k in POLICY_OPTIONS if k in kwargs}
    env = envs.make(name, **kwargs)
    prior = spec["prior"] if prior is None else prior
    defaults = dict(spec["defaults"])
    policy = default_policy(env, tuple(hidden), spec.get("init_scale", defaults["sigma"]), **policy_options)
    options = dict(kwargs, **policy_options, preset=preset)
    if tuple(hidden) != (8,):
        options["hidden"] = [int(h) for h in hidden]
    if isinstance(prior, str):
        options["prior"] = prior
    model = Model(name=name, env=env, policy=policy, prior=prior, defaults=defaults,
                  solved_threshold=float(spec["threshold"]), options=options)
    model.log_prior  # validate the prior now, not inside a trace
    return model


BRAX_PREFIX = envs.BRAX_PREFIX
# Brax tasks with a threshold of ours (Brax has none): the inverted pendulum's 1 a step up to 1000
BRAX_THRESHOLDS = {"inverted_pendulum": 950.0}


def brax_model(name: str, *, solved_threshold: float | None = None, prior: Any = "normal:1",
               **params: Any) -> Model:
    """``"brax:NAME"`` as a model: ``envs.make`` of it (``params``: ``max_steps``, ``backend``, ...), the
    clipped Gaussian MLP over Brax's [-1, 1] actions, the generic defaults of ``custom``, and
    ``BRAX_THRESHOLDS`` unless ``solved_threshold``."""
    threshold = BRAX_THRESHOLDS.get(name) if solved_threshold is None else solved_threshold
    if threshold is None:
        raise ValueError(f"brax {name} has no known solved threshold: give solved_threshold "
                         f"(--solved-threshold); known: {', '.join(BRAX_THRESHOLDS)}")
    env = envs.make(BRAX_PREFIX + name, **params)
    options = dict(params, solved_threshold=float(threshold))
    if isinstance(prior, str):
        options["prior"] = prior
    return custom(env, name=BRAX_PREFIX + name, solved_threshold=threshold, prior=prior, options=options)


def rebuild(attrs) -> Model | None:
    """The model a run or a portfolio was made with, from its attrs (``model``, ``model_options``,
    ``policy``), or None where it cannot be rebuilt: a model of one's own, a user's network."""
    import json

    name = attrs.get("model")
    if attrs.get("policy", "mlp") not in ("mlp", "gaussian-mlp"):  # a user's network: only its code rebuilds it
        return None
    if name not in ALL_NAMES and not str(name).startswith((GYMNAX_PREFIX, BRAX_PREFIX)):
        return None
    try:
        return get(name, **json.loads(attrs.get("model_options", "{}")))
    except ValueError:  # a custom model named like a gymnax one
        return None


def get(name: str, *, preset: str = "default", prior: Any = None,
        hidden: tuple[int, ...] = (8,), **env_kwargs: Any) -> Model:
    """One of ``NAMES``, or ``"gymnax:NAME"`` (``gymnax_model``; ``env_kwargs`` are its
    parameters and ``solved_threshold``). ``preset``: ``"default"`` (the measured best) or
    ``"paper"`` (the paper's setting as we read it).
    ``prior``: ``"box"`` (the paper's), ``"box:WIDTH"``, ``"normal:SCALE"``, ``"flat"``, a
    numpyro distribution or a callable (default: the preset's); ``env_kwargs`` go to
    ``envs.make`` (e.g. ``obs="coords"``, ``pit="restart"``) over the preset's."""
    if isinstance(name, str) and name.startswith(GYMNAX_PREFIX):
        return gymnax_model(name[len(GYMNAX_PREFIX):], prior=prior or "normal:1", **env_kwargs)
    if isinstance(name, str) and name.startswith(BRAX_PREFIX):
        return brax_model(name[len(BRAX_PREFIX):], prior=prior or "normal:1", **env_kwargs)
    if name in CONTINUOUS:
        return continuous_model(name, preset=preset, prior=prior, hidden=hidden, **env_kwargs)
    if name not in NAMES:
        raise ValueError(f"name must be one of {ALL_NAMES} or 'gymnax:<name>', got {name!r}")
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
        prior = _GRID_PRIOR.get(name, spec.get("prior", "box")) if spec is _GRID_DEFAULT else spec.get("prior", "box")
    env = envs.make(name, **env_kwargs)
    defaults = {**_COMMON, **_DEFAULTS[name], **spec.get("defaults", {})}
    if spec is _GRID_DEFAULT and name in _GRID_STEPS:  # the exploration keeps its share of the run
        scale = _GRID_STEPS[name] / defaults["num_steps"]
        novelty = defaults["novelty"]
        defaults.update(num_steps=_GRID_STEPS[name],
                        novelty={**novelty, "explore_steps": int(novelty["explore_steps"] * scale)})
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


__all__ = ["ALL_NAMES", "BRAX_PREFIX", "BRAX_THRESHOLDS", "CONTINUOUS", "GYMNAX_THRESHOLDS", "Model", "NAMES",
           "PRESETS", "brax_model", "continuous_model", "custom", "generic_sigma", "get", "grid_optimal_return",
           "gymnax_model", "rebuild"]
