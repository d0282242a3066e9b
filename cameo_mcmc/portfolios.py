"""A portfolio of distinct retained policies: keep them, reload them, replay them in gymnasium.

The point of sampling optimal policies is to use the different ones. ``portfolio(idata, model)``
takes the retained policies of a run (the accepted points after a burn-in, docs/design.md §1),
scores each on fresh episodes, keeps one policy per *behaviour* and returns an
``xarray.Dataset``:

- ``theta[policy, param]`` and where it came from (``chain``, ``draw``);
- ``validated_mean_return`` and ``validated_returns``: each kept policy on ``num_episodes``
  other fresh episodes (the selection's ``mean_return`` is a maximum over the candidates,
  biased up; this one is not);
- its risk profile from ``num_episodes`` fresh episodes: ``mean_return``, quantiles
  ``q05 .. q95``, ``cvar10`` (mean of the worst 10 % of episodes), ``failure_prob`` (cliff or
  pit, the pole fell, the acrobot never swung up), ``path_length``, ``solved`` (the model's
  test on the mean) and the episodes' ``returns[policy, episode]``;
- its behaviour descriptor ``visits[policy, feature]`` (state-visitation law: grid cells, or
  an 8 x 8 histogram of cart position x pole angle / cos theta1 x cos theta2) and on the grids
  its greedy ``path`` (cells, gymnasium numbering).

Deduplication (``distinct``): ``"path"`` (grids: one policy per greedy path), ``"visits"``
(greedy, best mean return first: a policy joins when its Jensen-Shannon distance of
visitation to every policy already kept is at least ``min_distance``), ``"theta"`` (distinct
parameter vectors) or ``"none"``. The representative of a behaviour is its best-scoring
policy. ``save`` writes NetCDF (h5netcdf, atomic, no pickle); ``load`` reads it back;
``load_policy(file, i)`` gives a callable ``policy(obs) -> action`` that plays in gymnasium.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr

from . import models
from .diagnostics import behaviour as bh
from .diagnostics.best_policies import VALIDATION
from .diagnostics.report import model_from_idata
from .envs.grids import GridWorld
from .files import atomic_write
from .kernels import hyperparameters as hp

FORMAT = "cameo-mcmc portfolio 1"
DISTINCT = ("path", "visits", "theta", "none")
PROFILE = ("mean", "q05", "q25", "median", "q75", "q95", "cvar10", "failure_prob", "path_length")


def default_distinct(model) -> str:
    """``"path"`` on the grids, ``"visits"`` on the control tasks."""
    return "path" if isinstance(model.env, GridWorld) else "visits"


def _checked(idata, model, distinct, burn_in, num_episodes, max_candidates, max_policies, min_distance):
    """``portfolio``'s arguments validated (one-line errors) and its model rebuilt where not given."""
    if model is None:
        model = model_from_idata(idata)
        if model is None:
            raise ValueError("the run's model is not one of cameo_mcmc.models: pass model=")
    distinct = distinct or default_distinct(model)
    if distinct not in DISTINCT:
        raise ValueError(f"distinct must be one of {DISTINCT}, got {distinct!r}")
    grid = isinstance(model.env, GridWorld)
    if distinct == "path" and not grid:
        raise ValueError(f"distinct='path' needs a grid (cliff, gridworld); {model.name} has no "
                         f"greedy path: use 'visits'")
    if not 0.0 <= hp.number("burn_in", burn_in, "a fraction in [0, 1)") < 1.0:
        raise ValueError(f"burn_in must be in [0, 1), got {burn_in!r}")
    num_episodes = hp.count("num_episodes", num_episodes)
    max_candidates = hp.count("max_candidates", max_candidates)
    if max_policies is not None:
        max_policies = hp.count("max_policies", max_policies)
    hp.unit_interval("min_distance (a Jensen-Shannon distance)", min_distance)
    return model, distinct, num_episodes, max_candidates, max_policies


def _attrs(idata, model, **selection) -> dict:
    """The portfolio's attrs: the run's kernel and hyperparameters, the policy class, the selection."""
    attrs_in = idata.posterior.attrs
    hyper = json.loads(attrs_in.get("hyperparameters", "{}"))
    attrs = {
        "format": FORMAT,
        "model": model.name,
        "model_options": json.dumps(getattr(model, "options", {}), sort_keys=True),
        "kernel": str(attrs_in.get("kernel", "custom")),
        "hyperparameters": attrs_in.get("hyperparameters", "{}"),
        "temperature": float(hyper.get("temperature", float("nan"))),
        "run_seed": int(attrs_in.get("seed", -1)),
        "obs_size": int(model.policy.obs_size), "num_actions": int(model.policy.num_actions),
        "action_size": int(getattr(model.policy, "action_size", 0)),
        "hidden": json.dumps(list(getattr(model.policy, "hidden", ()))),
        "policy": str(getattr(model.policy, "kind", "custom")), "policy_description": model.policy.describe(),
        **selection,
        "solved_threshold": float(model.solved_threshold),
    }
    return attrs


def portfolio(idata, model=None, *, solved: bool = False, distinct: str | None = None,
              min_distance: float = 0.2, num_episodes: int = 100, burn_in: float = 0.5,
              max_candidates: int = 400, max_policies: int | None = None, seed: int = 0):
    """The distinct retained policies of a run, best mean return first (module docstring).

    ``model`` defaults to the run's own (rebuilt from ``idata``'s attrs). ``solved=True`` keeps
    only the policies whose fresh episodes solve the task in mean. Evaluation episodes use
    ``jax.random.key(seed)``; the candidates are the accepted draws after ``burn_in`` (a
    fraction of the draws), evenly thinned to ``max_candidates``.

    Parameters
    ----------
    idata : arviz.InferenceData
        A run (``to_inference_data``, ``cameo-mcmc run``'s ``idata.nc``).
    model : Model, optional
        Required for a model of one's own.
    solved : bool
        Keep only the solving policies.
    distinct : str, optional
        ``"path"``, ``"visits"``, ``"theta"`` or ``"none"`` (module docstring; the default is
        ``"path"`` on the grids, ``"visits"`` elsewhere).
    min_distance : float
        ``"visits"``' Jensen-Shannon threshold.
    num_episodes : int
        Fresh episodes per candidate, and as many again for the validated score.
    burn_in : float
        The fraction of draws left out.
    max_candidates, max_policies : int
        Candidates scored; policies kept (all distinct ones by default).
    seed : int
        The evaluation episodes' key.

    Returns
    -------
    xarray.Dataset
        One row per kept policy (module docstring), best mean return first.
    """
    model, distinct, num_episodes, max_candidates, max_policies = _checked(
        idata, model, distinct, burn_in, num_episodes, max_candidates, max_policies, min_distance)
    grid = isinstance(model.env, GridWorld)

    chain, draw = bh.retained_index(idata.sample_stats["is_accepted"].values, burn_in, max_candidates)
    positions = np.asarray(idata.posterior["theta"].values, np.float32)
    thetas = positions[chain, draw]
    b = bh.evaluate_policies(model, thetas, jax.random.key(seed), num_episodes)
    prof = bh.risk_profile(b)
    is_solved = np.asarray(model.solved(b.returns), bool) if len(thetas) else np.zeros(0, bool)
    paths = ([" ".join(map(str, p)) for p in bh.greedy_paths(model.env, model.policy, thetas)]
             if grid else [""] * len(thetas))
    order = np.argsort(-prof["mean"], kind="stable")
    if solved:
        order = order[is_solved[order]]
    kept = bh.select(order, distinct, thetas=thetas, visits=b.visits, paths=paths, min_distance=min_distance)
    if max_policies is not None:
        kept = kept[:max_policies]
    k = np.asarray(kept, int)
    # scored again on other fresh episodes: the selection's means are maxima (biased up)
    validated = (bh.evaluate_policies(model, thetas[k], jax.random.fold_in(jax.random.key(seed), VALIDATION),
                                      num_episodes).returns if len(k) else np.zeros((0, num_episodes)))

    data = {
        "theta": (("policy", "param"), thetas[k]),
        "chain": (("policy",), chain[k].astype(np.int32)),
        "draw": (("policy",), draw[k].astype(np.int32)),
        "solved": (("policy",), is_solved[k].astype(np.int8)),
        "returns": (("policy", "episode"), np.asarray(b.returns, np.float32)[k]),
        "validated_returns": (("policy", "episode"), np.asarray(validated, np.float32)),
        "validated_mean_return": (("policy",), np.asarray(validated, np.float64).mean(axis=1)),
        "visits": (("policy", "feature"), np.asarray(b.visits, np.float32)[k]),
    }
    for name in PROFILE:
        data["mean_return" if name == "mean" else name] = (("policy",), np.asarray(prof[name], np.float64)[k])
    if grid:
        data["path"] = (("policy",), np.asarray([paths[i] for i in k], dtype=object).astype(str))
    attrs = _attrs(idata, model, distinct=distinct, min_distance=float(min_distance), solved_only=int(bool(solved)),
                   num_episodes=int(num_episodes), evaluation_seed=int(seed), burn_in=float(burn_in),
                   candidates=int(len(thetas)), candidates_solved=int(is_solved.sum()))
    coords = {"policy": np.arange(len(k)), "param": model.policy.param_names(),
              "episode": np.arange(num_episodes)}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def save(ds, path: str | os.PathLike) -> str:
    """Write a portfolio as NetCDF atomically (a temporary file, then a rename).

    Parameters
    ----------
    ds : xarray.Dataset
        A portfolio (``portfolio``).
    path : str or PathLike

    Returns
    -------
    str
        The path written.
    """
    return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf"), ".nc")


def load(path: str | os.PathLike):
    """Read a portfolio written by ``save`` (or ``cameo-mcmc export``).

    Parameters
    ----------
    path : str or PathLike

    Returns
    -------
    xarray.Dataset
        A missing, corrupt or foreign file is one ``ValueError`` line.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"no portfolio file at {path}")
    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            ds = ds.load()
    except Exception as e:  # noqa: BLE001 - corrupt or foreign file
        raise ValueError(f"{path} is not a readable NetCDF portfolio ({type(e).__name__})") from None
    if ds.attrs.get("format") != FORMAT or "theta" not in ds:
        raise ValueError(f"{path} is not a cameo-mcmc portfolio (no format attribute {FORMAT!r})")
    return ds


@dataclass
class GymnasiumPolicy:
    """A retained policy as a callable for gymnasium: ``action = policy(obs)``.

    ``obs`` is what gymnasium's env returns (a Box vector, or a Discrete cell index on the
    grids, converted to the observation the policy was sampled with). ``greedy=True`` plays
    the most probable action (on a continuous task the mean action, clipped to the box);
    otherwise an action is drawn from u ~ U(0, 1) (one per action component), by the rule our
    rollouts use (``policy.act``: the inverse CDF of the softmax, or clip(m + s Phi^-1(u))),
    from ``numpy.random.default_rng(seed)``. A continuous action is a float32 array
    ``[action_size]``, as gymnasium's Box spaces take it.
    """

    theta: np.ndarray
    model: Any
    greedy: bool = False
    seed: int | None = None
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        self.theta = np.asarray(self.theta, np.float32)
        self.rng = np.random.default_rng(self.seed)
        self._cells = None
        if isinstance(self.model.env, GridWorld):
            env = self.model.env
            self._cells = np.stack([np.asarray(env.observe(env.from_index(jnp.int32(s))))
                                    for s in range(env.num_cells)]).astype(np.float32)

    def observation(self, obs) -> np.ndarray:
        """gymnasium's observation -> the policy's input."""
        if self._cells is not None and np.ndim(obs) == 0:
            return self._cells[int(obs)]
        return np.asarray(obs, np.float32).reshape(-1)

    def probs(self, obs) -> np.ndarray:
        """pi_theta(. | obs) in float32, as our JAX forward pass computes it (discrete actions)."""
        if self.model.env.continuous:
            raise ValueError(f"{self.model.name} has continuous actions: a density, not probabilities")
        logits = np.asarray(self.model.policy.numpy_logits(self.theta, self.observation(obs)), np.float32)
        z = np.exp(logits - logits.max())
        return z / z.sum()

    def __call__(self, obs) -> int | np.ndarray:
        if self.model.env.continuous:
            policy = self.model.policy
            u = None if self.greedy else self.rng.random(policy.action_size)
            return policy.numpy_act(self.theta, self.observation(obs), u)
        p = self.probs(obs)
        if self.greedy:
            return int(np.argmax(p))
        u = self.rng.random()
        return int(min(np.sum(u > np.cumsum(p)[:-1]), len(p) - 1))


def load_policy(path_or_portfolio, i: int = 0, *, greedy: bool = False, seed: int | None = None,
                model=None) -> GymnasiumPolicy:
    """Policy ``i`` of a saved portfolio (a path or a Dataset) as ``policy(obs) -> action``.
    ``model``: the model it was sampled with, required for a model of one's own (a user's
    network or environment cannot be rebuilt from the file); its parameters must match.

    Parameters
    ----------
    path_or_portfolio : str, PathLike or xarray.Dataset
    i : int
        The policy's row (0: the best).
    greedy : bool
        Play the most likely action instead of sampling pi_theta.
    seed : int, optional
        The action sampler's seed.
    model : Model, optional

    Returns
    -------
    GymnasiumPolicy
        ``policy(obs) -> action`` for gymnasium's own environment; ``policy.info`` says where it
        came from and how it scored.
    """
    ds = path_or_portfolio if hasattr(path_or_portfolio, "attrs") else load(path_or_portfolio)
    n = ds.sizes["policy"]
    if isinstance(i, bool) or not (isinstance(i, (int, np.integer)) and -n <= i < n):
        raise ValueError(f"i must be a policy index in [0, {n}), got {i!r} (the portfolio holds {n})")
    model = model if model is not None else _rebuild(ds)
    names = [str(x) for x in ds["param"].values]
    if model.policy.num_params != len(names) or model.policy.param_names() != names:
        raise ValueError(f"the model's policy ({model.policy.describe()}) is not the portfolio's "
                         f"({ds.attrs.get('policy_description', len(names))}: {len(names)} parameters)")
    info = {k: ds[k].values[i].item() for k in ("chain", "draw", "mean_return", "cvar10", "failure_prob")}
    if "path" in ds:
        info["path"] = str(ds["path"].values[i])
    return GymnasiumPolicy(ds["theta"].values[i], model, greedy=greedy, seed=seed, info=info)


def _rebuild(ds):
    model = models.rebuild(ds.attrs)
    if model is None:
        raise ValueError(f"the portfolio's model {ds.attrs['model']!r} ({ds.attrs.get('policy_description', 'custom')}) "
                         f"is one of your own: pass model= (the model it was sampled with)")
    return model
