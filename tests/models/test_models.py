import jax
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.episodes.controllers import cartpole_balancer


@pytest.mark.parametrize("name", models.NAMES)
def test_models_have_what_the_kernels_need(name):
    m = models.get(name)
    assert m.env.name == name
    assert m.policy.hidden == (8,) and m.policy.obs_size == m.env.obs_size
    d = m.defaults
    assert d["num_episodes"] == (5 if name in ("cartpole", "acrobot") else 20) and d["sigma"] > 0 and d["temperature"] > 0
    assert 0 < d["gamma"] <= 1
    # The default K: the control tasks' exact chains at N = 5 get about the paper's env steps in
    # 1000 (cartpole) and 4000 (acrobot) steps; the cliff K = 16000, the gridworld 8000 (models/__init__.py).
    assert d["num_steps"] == {"cartpole": 1000, "acrobot": 4000, "cliff": 16000, "gridworld": 8000}[name]
    paper = models.get(name, preset="paper").defaults
    # the paper preset stays the paper's: K, N = 20, T = 1, its utility and Algorithm 1's kernel
    assert paper["num_steps"] == {"cartpole": 200, "acrobot": 500, "cliff": 500, "gridworld": 500}[name]
    assert (paper["num_episodes"], paper["temperature"], paper.get("utility", "mean-exp")) == (20, 1.0, "mean-exp")
    assert paper.get("kernel", "cameo") == "cameo"


def test_solved_thresholds():
    assert models.get("cartpole").solved_threshold == 475
    assert models.get("acrobot").solved_threshold == -100
    # Cliff: 13 moves (up, 11 right, down) -> 12 * -1 + 10 = -2; one move worse: -3.
    assert models.get("cliff").solved_threshold == -3
    # Gridworld: 6 moves -> 5 * -1 + 10 = 5; within one move: 4.
    assert models.get("gridworld").solved_threshold == 4
    assert models.get("cliff", rewards="gymnasium").solved_threshold == -14


def test_solved_on_a_balancing_policy():
    m = models.get("cartpole")
    theta = cartpole_balancer(m.policy, gain=2.0)
    returns = m.evaluate(theta, jax.random.key(0), 50)
    assert bool(m.solved(returns))
    assert not bool(m.solved(m.evaluate(m.policy.init(jax.random.key(1)), jax.random.key(0), 50)))


def test_bad_input():
    with pytest.raises(ValueError, match="name must be one of"):
        models.get("nope")
    with pytest.raises(ValueError, match="prior"):
        models.get("cliff", prior="wide")


def test_presets():
    """preset="paper" is the paper as we read it; "default" the study's choice; the
    options recorded in the model rebuild the same model (reports and resumes rely on it)."""
    paper = models.get("cliff", preset="paper")
    assert paper.prior == "box" and paper.env.pit == "terminal" and paper.env.obs == "onehot"
    assert paper.defaults["mu"] == 0.5 and "curiosity_weight" not in paper.defaults
    algo = cm.cameo(paper)
    assert algo.hyperparameters["curiosity_weight"] is None and algo.hyperparameters["refresh_current"]
    d = models.get("cliff")
    assert d.env.pit == "restart" and d.prior == "normal:10" and d.defaults["mu"] == 1.0  # proper: flat does not integrate
    assert models.get("gridworld").prior == "normal:10"
    algo = cm.cameo(d)  # the default preset's CAMEO: the shared novelty, annealed off
    assert algo.hyperparameters["curiosity"] == "counts" and algo.hyperparameters["explore_steps"] > 0
    assert not algo.hyperparameters["refresh_current"] and d.algorithm().kernel_name == "cameo-novelty"
    with pytest.raises(ValueError, match="cameo-paper"):  # an option of the paper's Phi: an error naming it,
        cm.cameo(d, mu=1.0)  # not a quiet switch of kernels
    phi = d.algorithm("cameo-paper", mu=1.0)
    assert phi.hyperparameters["curiosity"]["aggregation"] == "standardised"
    again = models.get("cliff", **paper.options)
    assert again.env == paper.env and again.prior == paper.prior and again.defaults == paper.defaults
    # cartpole: the default preset's kernel is the study's choice, the paper preset the paper's
    cp, cp_paper = models.get("cartpole"), models.get("cartpole", preset="paper")
    assert cp.algorithm().kernel_name == "pm" and cp.algorithm().hyperparameters["utility"] == "exp-mean"
    assert cp.algorithm().hyperparameters["correlation"] == 0.9
    # MCwM on the same model drops the default correlation (it keeps no noise), but not a given one
    assert "correlation" not in cm.mcwm(cp).hyperparameters
    with pytest.raises(ValueError, match="correlation is for the exact kernel"):
        cm.mcwm(cp, correlation=0.5)
    assert cp_paper.algorithm().kernel_name == "cameo-paper" and cp_paper.prior == "box"
    assert cm.mcwm(cp_paper).hyperparameters["utility"] == "mean-exp"
    assert models.get("cliff", preset="paper", pit="restart").env.pit == "restart"  # override
    with pytest.raises(ValueError, match="preset"):
        models.get("cliff", preset="best")
    # The preset's pit yields to CliffWalking's rule; a pit the user passes is still checked.
    assert models.get("cliff", rewards="gymnasium").env.pit == "restart"
    with pytest.raises(ValueError, match="restarts"):
        models.get("cliff", rewards="gymnasium", pit="terminal")
    # model.algorithm(): the preset's kernel by default, any of the three by name.
    assert d.algorithm().kernel_name == "cameo-novelty" and paper.algorithm().kernel_name == "cameo-paper"
    assert d.algorithm("mcwm").kernel_name == "mcwm"
    with pytest.raises(ValueError, match="kernel must be one of"):
        d.algorithm("hmc")


class _FirstRollout(Exception):
    pass


def _files_the_model_passes(model, kernel):
    """The project files whose functions hold ``model`` in their frame, in call order, from
    ``model.algorithm(kernel)`` through ``sample`` to the first ``episodes/rollout.py:rollout``
    or ``episodes/pool.py:pool_rollout`` (the trace stops there, before anything compiles)."""
    import os
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(cm.__file__)))
    seen = []

    def tracer(frame, event, arg):
        if event != "call" or not frame.f_code.co_filename.startswith(root):
            return None
        path = os.path.relpath(frame.f_code.co_filename, root)
        first = (path.endswith(os.path.join("episodes", "rollout.py")) and frame.f_code.co_name == "rollout") or (
            path.endswith(os.path.join("episodes", "pool.py")) and frame.f_code.co_name == "pool_rollout")
        if first:  # the first episodes, from either engine (episodes.engines)
            seen.append(path)
            raise _FirstRollout
        if any(v is model for v in frame.f_locals.values()) and (not seen or seen[-1] != path):
            seen.append(path)
        return None

    sys.settrace(tracer)
    try:
        cm.sample(model.algorithm(kernel), jax.random.key(0), num_chains=2, num_steps=1, progress=False)
    except _FirstRollout:
        pass
    finally:
        sys.settrace(None)
    return seen


@pytest.mark.parametrize("name,kernel", [("cliff", None), ("cartpole", None), ("gridworld", "mcwm"),
                                         ("acrobot", "cameo-paper")])
def test_a_model_reaches_its_first_rollout_through_few_files(name, kernel):
    """From ``model.algorithm()`` to the first rollout the model passes the model, its spec, its
    kernel module, the driver and the rollout: at most 6 files, none visited twice. Fails when
    the glue that turns a model into a kernel spreads out again (a registry hop, defaults read
    in a helper module, a kernel module calling another kernel's builder)."""
    files = _files_the_model_passes(models.get(name), kernel)
    assert files[-1].endswith(("rollout.py", "pool.py")), files
    assert len(files) <= 6 and len(set(files)) == len(files), files
