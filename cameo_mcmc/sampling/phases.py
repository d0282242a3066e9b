"""A kernel's phases, read from its spec (``kernels.specs``): the exploration fitted to the run,
ended at an env-step budget, and marked in the result.

A kernel with an exploration phase (``cameo-novelty``: a novelty bonus annealed to 0 by
``explore_steps``, then the exact chain) has a default schedule made for the model's own run
length (``model.defaults["num_steps"]``). ``sample`` of another length explores the same
fraction of it: the model's ``explore_steps`` and ``anneal_steps`` scaled by ``num_steps /
defaults["num_steps"]`` (said in ``metadata["phases"]``). A schedule the user gave is kept as
given, and one that leaves no retained draw (``explore_steps >= num_steps``) is refused in one
line. ``sample_budget`` gives the exploration the model's share of the env-step budget and
the exact chain the rest (``explore_in_budget``). The CLI and the API run the same code.
"""

from __future__ import annotations


import jax

from ..kernels import specs

__all__ = ["explore_in_budget", "fit_exploration", "phases_of", "rebuild"]


def _exploring(algorithm) -> tuple[specs.KernelSpec | None, dict]:
    spec = specs.spec_of(algorithm)
    h = dict(getattr(algorithm, "hyperparameters", {}) or {})
    if spec is None or "exploration" not in spec.phases or h.get("explore_steps") is None:
        return None, h
    return spec, h


rebuild = specs.rebuilt  # the kernel with another schedule (explore_steps, anneal_steps), the rest kept


def phases_of(algorithm, num_steps: int) -> dict:
    """``{"exploration": [0, E], "exact": [E, K]}`` for a kernel with an exploration phase,
    ``{"moving": [0, K]}`` for one whose target moves, ``{"exact": [0, K]}`` otherwise."""
    spec = specs.spec_of(algorithm)
    h = getattr(algorithm, "hyperparameters", {}) or {}
    if spec is not None and "exploration" in spec.phases:
        e = h.get("explore_steps")
        if e is None:
            return {"moving": [0, num_steps]}
        e = min(int(e), num_steps)
        return {"exploration": [0, e], "exact": [e, num_steps]}
    if spec is not None and "moving" in spec.phases:
        return {"moving": [0, num_steps]}
    return {"exact": [0, num_steps]}


def fit_exploration(algorithm, num_steps: int):
    """(the algorithm ``sample`` runs for ``num_steps`` fresh steps, what it says about it):
    the model's default exploration scaled to the run, a given one kept, or a one-line
    ``ValueError`` when a given one leaves no retained draw (module docstring)."""
    spec, h = _exploring(algorithm)
    if spec is None:
        return algorithm, {}
    model = algorithm.model
    explore, anneal = int(h["explore_steps"]), int(h.get("anneal_steps") or 0)
    if h.get("explore_steps_given", True) or "num_steps" not in model.defaults:
        if explore >= num_steps:
            raise ValueError(f"{spec.name} explores for explore_steps={explore} steps but the run has num_steps="
                             f"{num_steps}: no draw would come from the task's target; pass num_steps > {explore} "
                             f"or a shorter explore_steps (e.g. {max(num_steps // 4, 1)})")
        return algorithm, {}
    default_steps = int(model.defaults["num_steps"])
    if num_steps == default_steps:
        return algorithm, {}
    fitted = int(round(explore * num_steps / default_steps))
    fitted_anneal = min(int(round(anneal * num_steps / default_steps)), fitted)
    note = {"explore_steps": fitted, "anneal_steps": fitted_anneal,
            "fitted_from": {"explore_steps": explore, "anneal_steps": anneal, "num_steps": default_steps}}
    return rebuild(algorithm, explore_steps=fitted, anneal_steps=fitted_anneal), {"exploration_fitted": note}


def explore_in_budget(algorithm, rng_key, *, num_chains: int, budget: int, segment: int, progress: bool,
                      run_budget):
    """``sample_budget`` of a kernel with an exploration phase: the exploration takes the
    model's share of the budget (``explore_steps / defaults["num_steps"]``, in env steps), then
    the chains' schedule clock is moved to its end and the exact chain spends the rest. One
    compiled step for both phases: the schedule's exploration is made longer than the
    exploration budget can last (every MH step simulates >= chains x N env steps;
    ``run_budget`` overshoots by < one segment). Returns (first phase's result, second's), or
    None when the kernel has no exploration phase of finite length."""
    spec, h = _exploring(algorithm)
    if spec is None or "num_steps" not in algorithm.model.defaults:
        return None
    explore_budget = max(1, int(budget * h["explore_steps"] / algorithm.model.defaults["num_steps"]))
    bound = -(-explore_budget // (num_chains * h["num_episodes"])) + 2 * segment
    algorithm = rebuild(algorithm, explore_steps=bound, anneal_steps=0)
    first = run_budget(algorithm, jax.random.fold_in(rng_key, 1), budget=explore_budget, initial_state=None)
    spent = first.metadata["env_steps"]
    exact = spec.end_exploration(first.final_state, bound)  # w = 0 from the next step on
    rest = run_budget(algorithm, jax.random.fold_in(rng_key, 2), budget=max(1, budget - spent), initial_state=exact)
    return first, rest
