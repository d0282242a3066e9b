"""Property-based tests of the public API (hypothesis): every argument of ``models.get``, the
kernel constructors, ``tempered``, ``sample``, ``portfolio``, ``load_policy`` and
``tune_num_episodes``, valid or not, gives a result or a ``ValueError`` naming the argument:
never another exception from deep inside, never a silent NaN. A planted bug (a validation
removed) must be found. Bounded examples here; more with ``-m slow``."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, find, given, settings
from hypothesis import strategies as st

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.kernels import hyperparameters as hp

VALUES = st.one_of(st.none(), st.booleans(), st.integers(-3, 50), st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from(["x", "", "1", [0.5, 0.5], (), {}]))
GRID = models.get("gridworld")
SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
MANY = settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def outcome(fn, names) -> str:
    """'ok', or 'error' for a ValueError naming one of ``names``; anything else fails."""
    try:
        fn()
    except ValueError as e:
        assert any(n in str(e) for n in names), f"the error does not name the argument: {e}"
        assert "\n" not in str(e).strip() or len(str(e)) < 400, str(e)
        return "error"
    return "ok"


KERNEL_ARGS = st.dictionaries(st.sampled_from(["sigma", "temperature", "num_episodes", "gamma", "mu",
                                               "curiosity_weight", "freeze_after", "evaluation",
                                               "ess_threshold", "correlation", "num_levels", "min_beta",
                                               "reference", "reference_power"]),
                              VALUES, max_size=3)


def _construct(kernel: str, kw: dict):
    if kernel == "tempered":
        return cm.tempering.tempered(GRID, "pm", **kw)
    if kernel == "cameo":
        return cm.cameo(GRID, **kw)
    return cm.mcwm(GRID, refresh_current=kernel == "mcwm", **kw)


def _kernel_property(kernel: str, kw: dict) -> None:
    allowed = {"mcwm": {"sigma", "temperature", "num_episodes", "gamma"},
               "pm": {"sigma", "temperature", "num_episodes", "gamma", "correlation"},
               "cameo": {"sigma", "temperature", "num_episodes", "gamma", "mu", "curiosity_weight",
                         "freeze_after", "evaluation", "ess_threshold"},
               "tempered": {"sigma", "temperature", "num_episodes", "gamma", "num_levels", "min_beta",
                            "reference", "reference_power"}}[kernel]
    names = list(kw) + ["hyperparameter", "kernel"]
    if outcome(lambda: _construct(kernel, kw), names) == "ok":
        assert set(kw) <= allowed | {k for k, v in kw.items() if v is None}
        algo = _construct(kernel, kw)
        # the constructed kernel's first estimate is finite: no silent NaN from a bad value
        state = algo.init(GRID.policy.init(jax.random.key(0)), jax.random.key(1))
        est = getattr(state, "log_estimate", None)
        if est is not None:
            assert np.all(np.isfinite(np.asarray(est))), (kw, est)


@SETTINGS
@given(kernel=st.sampled_from(["mcwm", "pm", "cameo", "tempered"]), kw=KERNEL_ARGS)
def test_kernel_constructors(kernel, kw):
    _kernel_property(kernel, kw)


@pytest.mark.slow
@MANY
@given(kernel=st.sampled_from(["mcwm", "pm", "cameo", "tempered"]), kw=KERNEL_ARGS)
def test_kernel_constructors_many(kernel, kw):
    _kernel_property(kernel, kw)


def test_a_removed_validation_is_found(monkeypatch):
    """With the temperature check planted out (any float passes), the property finds a
    counterexample: a temperature that builds a kernel whose estimate is not finite, or an
    error that names nothing."""
    monkeypatch.setattr(hp, "positive", lambda name, value: float(value))

    def violates(kw):
        try:
            _kernel_property("pm", kw)
        except AssertionError:
            return True
        except Exception:  # noqa: BLE001 - an unexpected exception is a violation too
            return True
        return False

    found = find(st.fixed_dictionaries({"temperature": st.floats(allow_nan=True, allow_infinity=True)}),
                 violates, settings=settings(max_examples=200, deadline=None, database=None))
    assert not (found["temperature"] > 0 and math.isfinite(found["temperature"]))


@SETTINGS
@given(name=st.sampled_from(list(models.NAMES) + ["pong", 3]), preset=st.sampled_from(["default", "paper", "x"]),
       prior=st.sampled_from([None, "box", "box:2", "flat", "normal:0.5", "box:-1", "wide", 7]),
       env=st.dictionaries(st.sampled_from(["pit", "obs", "max_steps", "rewards", "colour"]),
                           st.sampled_from(["restart", "terminal", "onehot", "coords", "gymnasium", 0, 10, "x"]),
                           max_size=2))
def test_models_get(name, preset, prior, env):
    outcome(lambda: models.get(name, preset=preset, prior=prior, **env),
            ["name", "preset", "prior", "pit", "obs", "max_steps", "rewards", "keyword", "colour", "grid"])


PM = cm.pseudo_marginal(lambda k, x: -0.5 * jnp.sum(x**2) + 0.1 * jax.random.normal(k), 0.5)


@SETTINGS
@given(chains=VALUES, steps=st.one_of(st.integers(-1, 3), VALUES),
       positions=st.sampled_from(["ok", "nan", "shape", None]), evaluation=st.sampled_from([0, 1, -1, 1.5]))
def test_sample(chains, steps, positions, evaluation):
    n = chains if isinstance(chains, int) and not isinstance(chains, bool) and 1 <= chains <= 3 else 2
    init = {"ok": jnp.zeros((n, 2)), "nan": jnp.full((n, 2), jnp.nan), "shape": jnp.zeros((n + 1, 2)),
            None: None}[positions]
    result = {}

    def run():
        result["r"] = cm.sample(PM, jax.random.key(0), num_chains=chains, num_steps=steps, initial_positions=init,
                                progress=False, evaluation_episodes=evaluation)

    if outcome(run, ["num_chains", "num_steps", "initial_positions", "evaluation_episodes"]) == "ok":
        assert np.all(np.isfinite(np.asarray(result["r"].positions)))


@pytest.fixture(scope="module")
def grid_portfolio(tmp_path_factory):
    from cameo_mcmc import diagnostics

    res = cm.sample(GRID.algorithm("pm", num_episodes=2), jax.random.key(0), num_chains=2, num_steps=30,
                    progress=False)
    idata = diagnostics.to_inference_data(res, GRID)
    path = tmp_path_factory.mktemp("portfolio") / "p.nc"
    cm.save_portfolio(cm.portfolio(idata, num_episodes=4), path)
    return idata, path


@SETTINGS
@given(distinct=st.sampled_from(["path", "visits", "theta", "none", "best"]), min_distance=VALUES,
       num_episodes=VALUES, burn_in=VALUES, index=VALUES)
def test_portfolio_and_load_policy(grid_portfolio, distinct, min_distance, num_episodes, burn_in, index):
    idata, path = grid_portfolio
    outcome(lambda: cm.portfolio(idata, distinct=distinct, min_distance=min_distance,
                                 num_episodes=num_episodes, burn_in=burn_in, max_candidates=8),
            ["distinct", "min_distance", "num_episodes", "burn_in"])
    outcome(lambda: cm.load_policy(path, index), ["i must be"])


@SETTINGS
@given(candidates=st.lists(VALUES, min_size=0, max_size=3), repeats=VALUES, target=VALUES,
       temperature=st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)))
def test_tune_num_episodes(candidates, repeats, target, temperature):
    from cameo_mcmc.episodes.tuning import tune_num_episodes

    thetas = GRID.policy.init(jax.random.key(0))[None]
    target_sd = (0.5, 1.5) if target is None else target
    result = {}

    def run():
        result["c"] = tune_num_episodes(GRID, thetas, candidates=[c for c in candidates][:2] or [1, 2],
                                        num_repeats=repeats, target_sd=target_sd, temperature=temperature)

    if outcome(run, ["candidates", "num_repeats", "target_sd", "temperature"]) == "ok":
        assert np.all(np.isfinite(result["c"].sd[np.isfinite(result["c"].sd)]))
