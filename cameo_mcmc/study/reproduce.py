"""The reproduction study (``cameo-mcmc reproduce``): the paper's claims and the ablations,
over independent seeds, at one env-step budget per problem.

Each *variant* is a model preset, a kernel and its options. A variant runs ``seeds``
independent chains (each chain its own key, split from the study's seed; chains share
nothing, so they are independent replicates) until the problem's env-step budget is spent
(``sampler.sample_budget``: MCwM pays 2N episodes a step, exact PM N). Every chain is then
scored on fresh episodes: its final policy (``eval_episodes`` episodes: solved in mean at
the model's threshold, solved in its best episode, goal reached), its late retained
policies (the accepted points of the last half, thinned: the fraction that solve, their
greedy paths on the grids, their cosine similarity). Figures are means over chains with a
90 % interval (Wilson for fractions, Student t for means).

Claims of the paper checked (Sec. V): Cartpole solved at K = 200 and Acrobot at -80 by
K = 500 (MCwM, Algorithm 1); CAMEO solves the sparse grids where MCwM stays stuck;
CAMEO's retained theta are less correlated; the state visitation of retained policies is
diverse. The ablation changes one ingredient of the default preset at a time.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from dataclasses import dataclass, field
from typing import Any

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.diagnostics.behaviour import cosine_similarity, final_policies, mean_offdiagonal, path_risk, retained
from cameo_mcmc.diagnostics.inference_data import env_steps
from cameo_mcmc.envs.grids import GridWorld, shortest_paths
from cameo_mcmc.files import jsonable
from cameo_mcmc.sampling.ladder_adaptation import sample_tempered

Z90 = 1.6448536269514722  # two-sided 90 %


@dataclass(frozen=True)
class Variant:
    """One row of the study: ``kernel`` in ("mcwm", "pm", "cameo") on ``model`` built with
    ``models.get(model, preset=preset, prior=prior, **env)``, kernel options ``hyper``."""

    label: str
    model: str
    kernel: str
    preset: str = "default"
    prior: str | None = None
    env: dict = field(default_factory=dict)
    hyper: dict = field(default_factory=dict)
    group: str = "paper"
    budget_of: str | None = None  # run at the env-step budget this row's label spent (same model)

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

_LAMBDA_STD = dict(mu=1.0, curiosity_weight=1.0, curiosity=dict(aggregation="standardised"))


def variants(grids: tuple[str, ...] = ("cliff", "gridworld"),
             controls: tuple[str, ...] = ("cartpole", "acrobot")) -> list[Variant]:
    """The study's rows: the paper's setting (MCwM and CAMEO), the default preset, and the
    ablation of the default, one ingredient at a time."""

    out = []
    for c in controls:
        out.append(Variant(f"{c}: MCwM (paper)", c, "mcwm", preset="paper"))
        default, paper = models.get(c), models.get(c, preset="paper")
        if default.options != paper.options or default.prior != paper.prior:
            # the paper's MCwM (N, T, utility) on the default preset's prior
            same = {k: paper.defaults[k] for k in ("num_episodes", "temperature")}
            out.append(Variant(f"{c}: MCwM (default preset)", c, "mcwm", group="default",
                               hyper={**same, "utility": "mean-exp"}))
        if "kernel" in default.defaults:  # the model's default kernel at the paper's env-step budget
            out.append(Variant(default_label(c), c, default.defaults["kernel"], group="default",
                               budget_of=f"{c}: MCwM (paper)"))
    for g in grids:
        out += [
            Variant("MCwM, paper preset", g, "mcwm", preset="paper", group="paper"),
            Variant("CAMEO, paper preset (box, mu=0.5, mean L, terminal pit)", g, "cameo",
                    preset="paper", group="paper"),
            Variant("MCwM, default preset", g, "mcwm", group="default"),
            Variant("exact PM, default preset (lambda = 0)", g, "pm", group="default"),
            Variant(DEFAULT_CAMEO, g, "cameo", group="default"),
            Variant("CAMEO, the paper's Phi on the default preset (lambda = 1, standardised L)", g, "cameo",
                    hyper=_LAMBDA_STD, group="default"),
            # prior and pit, for the main job's kernel
            Variant("exact PM, prior: box (paper)", g, "pm", prior="box", group="ablation: prior"),
            Variant("exact PM, prior: box:5 (a wider box)", g, "pm", prior="box:5", group="ablation: prior"),
            Variant("exact PM, pit: terminal (ours before)", g, "pm", env=dict(pit="terminal"),
                    group="ablation: pit"),
            # prior
            Variant("prior: box (paper)", g, "cameo", prior="box", hyper=_LAMBDA_STD, group="ablation: prior"),
            Variant("prior: box:5 (a wider box)", g, "cameo", prior="box:5", hyper=_LAMBDA_STD,
                    group="ablation: prior"),
            Variant("prior: normal:5", g, "cameo", prior="normal:5", hyper=_LAMBDA_STD, group="ablation: prior"),
            # curiosity aggregation
            Variant("L: per-step mean (paper)", g, "cameo", hyper={**_LAMBDA_STD, "curiosity": dict(aggregation="mean")},
                    group="ablation: L aggregation"),
            Variant("L: sum over steps", g, "cameo", hyper={**_LAMBDA_STD, "curiosity": dict(aggregation="sum")},
                    group="ablation: L aggregation"),
            # curiosity weight at a fixed extrinsic temperature (mu = 1, T fixed)
            Variant("lambda = 3", g, "cameo", hyper={**_LAMBDA_STD, "curiosity_weight": 3.0},
                    group="ablation: curiosity weight"),
            Variant("mu = 0.5 mixing, R = 0.5 G + 0.5 L (G at T / mu)", g, "cameo",
                    hyper={**_LAMBDA_STD, "mu": 0.5, "curiosity_weight": 0.5}, group="ablation: curiosity weight"),
            # estimator
            Variant("MCwM-style refreshed current (paper)", g, "cameo", hyper={**_LAMBDA_STD, "refresh_current": True},
                    group="ablation: exact PM vs MCwM"),
            # pit
            Variant("pit: terminal (ours before)", g, "cameo", env=dict(pit="terminal"), hyper=_LAMBDA_STD,
                    group="ablation: pit"),
            # parallel tempering at its own budget, and the single chains at that budget and T
            Variant(PT_LABEL, g, "pt-pm", group="tempering"),
            Variant("exact PM, T = 0.5, pt-pm's budget", g, "pm", hyper=dict(temperature=0.5),
                    group="tempering", budget_of=PT_LABEL),
            Variant("MCwM, T = 0.5, pt-pm's budget", g, "mcwm", hyper=dict(temperature=0.5),
                    group="tempering", budget_of=PT_LABEL),
        ]
    return out


DEFAULT_CAMEO = "CAMEO, default preset (shared counts, annealed off; the main job's kernel)"
PT_LABEL = "pt-pm: NRPT over exact PM (12 levels, N(0, 1) reference, T = 0.5)"


def default_label(name: str) -> str:
    """The study's row of a control model's default kernel, named with its settings."""
    d = models.get(name).defaults
    rho = f", correlation {d['correlation']:g}" if d.get("correlation") is not None else ""
    return (f"{name}: default ({d['kernel']}, {d.get('utility', 'mean-exp')} utility, N = {d['num_episodes']}, "
            f"T = {d['temperature']:g}{rho}; the paper's MCwM budget)")


# ---------------------------------------------------------------------------- statistics


def wilson(successes: int, n: int, z: float = Z90) -> tuple[float, float, float]:
    """Fraction with a Wilson score interval (90 % by default)."""
    if n == 0:
        return float("nan"), float("nan"), float("nan")
    p = successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return p, max(0.0, centre - half), min(1.0, centre + half)


def mean_interval(x, level: float = 0.90) -> tuple[float, float, float]:
    """Mean with a Student-t interval over independent replicates."""
    from scipy import stats

    x = np.asarray(x, np.float64)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return float("nan"), float("nan"), float("nan")
    m = float(x.mean())
    if len(x) < 2:
        return m, float("nan"), float("nan")
    half = stats.t.ppf(0.5 + level / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return m, m - half, m + half


# ---------------------------------------------------------------------------- one variant


def run_variant(v: Variant, sizes: Sizes, seed: int, budget: int | None = None) -> dict[str, Any]:
    """Sample the variant's chains and score them; per-chain figures and their summaries.
    ``budget``: env steps per chain instead of the grid's (rows with ``budget_of``); pt-*
    rows run ``tempering.sample_tempered`` with the model's tempering defaults, and their
    env steps include the ladder adaptation."""

    t0 = time.perf_counter()
    model, algo = v.build()
    key = jax.random.key(seed)
    if v.kernel.startswith("pt-"):

        opts = dict(model.defaults.get("tempering", {}))
        steps = sizes.tempering_steps or opts.pop("num_steps", model.defaults["num_steps"])
        opts.pop("num_steps", None)
        if sizes.tempering_rounds:
            opts["rounds"] = sizes.tempering_rounds
        result = sample_tempered(model, key, kernel=v.kernel[3:], num_chains=sizes.seeds, num_steps=steps,
                                 **{**opts, **v.hyper})
        algo.hyperparameters.update(result.metadata["hyperparameters"])
    elif budget is not None:
        result = cm.sample_budget(algo, key, num_chains=sizes.seeds, budget=sizes.seeds * budget,
                                  segment=100)
    elif v.model in sizes.grid_budget:
        result = cm.sample_budget(algo, key, num_chains=sizes.seeds, budget=sizes.seeds * sizes.grid_budget[v.model],
                                  max_steps=sizes.max_steps)
    else:
        result = cm.sample(algo, key, num_chains=sizes.seeds, num_steps=sizes.control_steps[v.model],
                           progress=False)
    positions = np.asarray(result.positions)
    accepted = np.asarray(result.infos.is_accepted)
    k_final, k_late = jax.random.split(jax.random.fold_in(key, 12345))
    final = final_policies(model, positions[:, -1], k_final, sizes.eval_episodes)
    grid = isinstance(model.env, GridWorld)
    per_chain = dict(
        final_mean_return=final["mean_return"].tolist(),
        solved=final["solved_in_mean"].tolist(),
        best_episode_solved=final["solved_best_episode"].tolist(),
        goal_rate=final["goal_rate"].tolist() if grid else [float("nan")] * sizes.seeds,
        acceptance=accepted.mean(1).tolist(),
    )
    late_solved, late_n, paths, cos = [], [], [], []
    for c in range(sizes.seeds):
        kept = retained(positions[c:c + 1], accepted[c:c + 1], burn_in=0.5,
                        max_policies=sizes.late_policies)
        if len(kept) == 0:  # no acceptance in the late half: the chain sat on one point
            kept = positions[c:c + 1, -1]
        late = final_policies(model, kept, jax.random.fold_in(k_late, c), sizes.late_episodes)
        late_solved.append(float(late["solved_in_mean"].mean()))
        late_n.append(len(kept))
        cos.append(mean_offdiagonal(cosine_similarity(kept)))
        if grid:  # greedy paths of goal-reaching policies (>= 90 % of episodes on the goal)
            paths += [p for p, ok in zip(late.attrs["paths"], late["goal_rate"] >= 0.9)
                      if ok and p[-1] == model.env.goal]
    per_chain.update(late_solved=late_solved, late_policies=late_n, cosine=cos)
    solved = np.asarray(per_chain["solved"])
    out: dict[str, Any] = dict(
        label=v.label, model=v.model, kernel=v.kernel, preset=v.preset, prior=str(model.prior),
        group=v.group, env=dict(model.options), hyper=jsonable(algo.hyperparameters),
        chains=sizes.seeds,
        env_steps=int(env_steps(result.infos).sum()) + int((result.metadata or {}).get("adaptation_env_steps", 0)),
        mh_steps=int(positions.shape[1]), wall_s=time.perf_counter() - t0, per_chain=per_chain,
        solved=wilson(int(solved.sum()), sizes.seeds),
        best_episode_solved=wilson(int(np.sum(per_chain["best_episode_solved"])), sizes.seeds),
        final_mean_return=mean_interval(per_chain["final_mean_return"]),
        late_solved=mean_interval(late_solved),
        goal_rate=mean_interval(per_chain["goal_rate"]),
        acceptance=float(accepted.mean()),
        cosine=mean_interval(cos),
    )
    if grid:
        moves, n_short = shortest_paths(model.env)
        distinct = sorted(set(paths))
        shortest = [p for p in distinct if len(p) - 1 == moves and p[-1] == model.env.goal]
        out["paths"] = dict(
            shortest_total=n_short, shortest_found=len(shortest), distinct_goal_paths=len(distinct),
            edge=sum(path_risk(model.env, p) == "edge" for p in distinct),
            safe=sum(path_risk(model.env, p) == "safe" for p in distinct),
            lengths=sorted({len(p) - 1 for p in distinct}),
        )
    return out


def main_job(sizes: Sizes, seed: int, chains: int = 4) -> dict[str, Any]:
    """The README's main job, ``cameo-mcmc run cliff`` (the model's default kernel, 4 chains,
    its default K, final policies on 100 fresh episodes), repeated for ``main_job_runs``
    independent seeds: how many chains each run ends solved."""

    model = models.get("cliff")
    algo = model.algorithm()
    kernel = algo.kernel_name
    steps = sizes.main_job_steps or model.defaults["num_steps"]
    solved, walls = [], []
    for i in range(sizes.main_job_runs):
        t0 = time.perf_counter()
        key = jax.random.key(seed + 1000 + i)
        r = cm.sample(algo, key, num_chains=chains, num_steps=steps, progress=False)
        final = final_policies(model, np.asarray(r.final_state.position), jax.random.fold_in(key, 99), 100)
        solved.append(int(final["solved_in_mean"].sum()))
        walls.append(time.perf_counter() - t0)
    ok = sum(k >= 3 for k in solved)
    return dict(kernel=kernel, chains=chains, steps=steps, solved_per_run=solved,
                runs_meeting=wilson(ok, len(solved)), chain_solved=wilson(sum(solved), chains * len(solved)),
                wall_s=walls, seeds=[seed + 1000 + i for i in range(sizes.main_job_runs)])


def targets(rows: list[dict], job: dict | None) -> list[dict]:
    """The project's targets for the sparse grids, each with our figure and met / not met."""
    out = []

    def add(target, ours, met):
        out.append(dict(target=target, ours=ours, verdict="met" if met else "not met"))

    if job is not None:
        add(f"`cameo-mcmc run cliff` ({job['kernel']}, {job['chains']} chains x {job['steps']} steps): "
            ">= 3 of 4 chains solved",
            f"{sum(k >= 3 for k in job['solved_per_run'])} of {len(job['solved_per_run'])} runs "
            f"(solved chains per run {job['solved_per_run']}; chains solved {_fmt(job['chain_solved'], True)}; "
            f"wall {np.mean(job['wall_s']):.0f} s per run, compilation included)",
            job["runs_meeting"][0] >= 0.5)
    main = DEFAULT_CAMEO
    g = _find(rows, "gridworld", main)
    if g is not None:
        add("gridworld: >= 75 % of late retained draws solve (8 chains)", _fmt(g["late_solved"], True),
            g["late_solved"][0] >= 0.75)
        add("gridworld: greedy paths of retained policies cover >= 6 of the 8 shortest paths",
            f"{g['paths']['shortest_found']} of {g['paths']['shortest_total']}", g["paths"]["shortest_found"] >= 6)
    c = _find(rows, "cliff", main)
    if c is not None:
        add("cliff: among goal-reaching retained policies, the edge path and a safe path both appear",
            f"{c['paths']['edge']} edge, {c['paths']['safe']} safe distinct goal paths (lengths {c['paths']['lengths']})",
            c["paths"]["edge"] >= 1 and c["paths"]["safe"] >= 1)
    cp = (_find(rows, "cartpole", default_label("cartpole")) if "kernel" in models.get("cartpole").defaults
          else None) or _find(rows, "cartpole", "cartpole: MCwM (default preset)") \
        or _find(rows, "cartpole", "cartpole: MCwM (paper)")
    if cp is not None:
        k = int(round(cp["solved"][0] * cp["chains"]))
        add(f"cartpole: >= 7 of 8 chains solved at the paper's env-step budget ({cp['label']})",
            f"{k} of {cp['chains']}", k >= 7)
    pt = _find(rows, "cliff", PT_LABEL)
    if pt is not None:
        k = int(round(pt["solved"][0] * pt["chains"]))
        one = _find(rows, "cliff", "exact PM, T = 0.5, pt-pm's budget")
        beside = "" if one is None else (f"; single-temperature exact PM at the same budget and T: "
                                         f"{int(round(one['solved'][0] * one['chains']))} of {one['chains']}")
        add(f"cliff: pt-pm solves >= 7 of 8 chains ({pt['env_steps'] // pt['chains'] / 1e6:.0f}M env "
            f"steps a chain, adaptation included)", f"{k} of {pt['chains']}{beside}", k >= 7)
    ac = (_find(rows, "acrobot", default_label("acrobot")) if "kernel" in models.get("acrobot").defaults
          else None) or _find(rows, "acrobot", "acrobot: MCwM (paper)")
    if ac is not None:
        add(f"acrobot: mean final return over 8 chains >= -80 at the paper's env-step budget ({ac['label']})",
            _fmt(ac["final_mean_return"]), ac["final_mean_return"][0] >= -80)
    return out


# ---------------------------------------------------------------------------- the claims


def _fmt(t, pct=False) -> str:
    m, lo, hi = t
    if not np.isfinite(m):
        return "n/a"
    if pct:  # a fraction: the interval clipped to [0, 1]
        if not np.isfinite(lo):
            return f"{100 * m:.0f} %"
        return f"{100 * m:.0f} % [{100 * max(lo, 0.0):.0f}, {100 * min(hi, 1.0):.0f}]"
    if not np.isfinite(lo):
        return f"{m:.2f}"
    return f"{m:.2f} [{lo:.2f}, {hi:.2f}]"


def _find(rows, model, label):
    for r in rows:
        if r["model"] == model and r["label"] == label:
            return r
    return None


def claims(rows: list[dict]) -> list[dict]:
    """Each claim of the paper with our figure and a verdict."""
    out = []
    for name, label, test in (
        ("cartpole", "cartpole: MCwM (paper)", "solved"),
        ("cartpole", "cartpole: MCwM (default preset)", "solved"),
        ("acrobot", "acrobot: MCwM (paper)", "return"),
    ):
        r = _find(rows, name, label)
        if r is None:
            continue
        if test == "solved":
            p, lo, hi = r["solved"]
            verdict = "reproduced" if lo >= 0.5 else ("partly" if hi >= 0.5 else "not reproduced")
            out.append(dict(claim=f"Cartpole is solved by MCwM at K = {r['mh_steps']} (Sec. V-A; {r['preset']} preset)",
                            ours=f"{_fmt(r['solved'], True)} of chains solved (mean of 100 episodes >= 475)",
                            verdict=verdict))
        else:
            m, lo, hi = r["final_mean_return"]
            verdict = "reproduced" if lo >= -80 else ("within the interval" if hi >= -80 else "not reproduced")
            out.append(dict(claim=f"Acrobot: MCwM converges to a mean return of -80 at K = {r['mh_steps']} (Sec. V-A)",
                            ours=f"final mean return {_fmt(r['final_mean_return'])}",
                            verdict=verdict))
    for g in ("cliff", "gridworld"):
        for preset in ("paper", "default"):
            c = _find(rows, g, f"CAMEO, {preset} preset" + (" (box, mu=0.5, mean L, terminal pit)" if preset == "paper"
                                                           else DEFAULT_CAMEO[len("CAMEO, default preset"):]))
            m = _find(rows, g, f"MCwM, {preset} preset")
            if c is None or m is None:
                continue
            pc, pm_ = c["solved"][0], m["solved"][0]
            if pc >= 0.5 and c["solved"][1] > m["solved"][2]:
                verdict = "reproduced"
            elif pc > pm_:
                verdict = "CAMEO ahead, intervals overlap"
            else:
                verdict = "not reproduced"
            out.append(dict(
                claim=f"{g}: CAMEO solves it where MCwM stays stuck ({preset} preset, same env-step budget)",
                ours=f"solved chains CAMEO {_fmt(c['solved'], True)} vs MCwM {_fmt(m['solved'], True)}; "
                     f"late draws solved {_fmt(c['late_solved'], True)} vs {_fmt(m['late_solved'], True)}",
                verdict=verdict))
            mc, lo_c, hi_c = c["cosine"]
            mm, lo_m, hi_m = m["cosine"]
            verdict = ("reproduced" if np.isfinite(hi_c) and np.isfinite(lo_m) and hi_c < lo_m
                       else "not reproduced" if np.isfinite(mc) and np.isfinite(mm) and mc >= mm else "unclear")
            out.append(dict(
                claim=f"{g}: CAMEO's retained theta are less correlated than MCwM's ({preset} preset)",
                ours=(f"mean pairwise cosine of the retained theta within a chain, CAMEO "
                      f"{_fmt(c['cosine'])} vs MCwM {_fmt(m['cosine'])}"),
                verdict=verdict))
            if "paths" in c:
                p = c["paths"]
                out.append(dict(
                    claim=f"{g}: the solving policies take diverse paths ({preset} preset, Fig. 5)",
                    ours=(f"{p['distinct_goal_paths']} distinct goal paths of policies reaching the goal in >= 90 % "
                          f"of episodes, {p['shortest_found']} of the {p['shortest_total']} shortest paths; "
                          f"{p['edge']} edge, {p['safe']} safe; path lengths {p['lengths']}"),
                    verdict="reproduced" if p["distinct_goal_paths"] >= 2 else "not reproduced"))
    return out


# ---------------------------------------------------------------------------- writing


def _table(rows: list[dict]) -> list[list[str]]:
    head = ["model", "group", "variant", "kernel", "MH steps", "env steps (all chains)", "solved (chains)",
            "best episode solved", "late draws solved", "goal reached (final)", "final mean return",
            "acceptance", "cosine", "goal paths (shortest/of)"]
    body = []
    for r in rows:
        p = r.get("paths")
        body.append([
            r["model"], r["group"], r["label"], r["kernel"], str(r["mh_steps"]), f"{r['env_steps']:,}",
            _fmt(r["solved"], True), _fmt(r["best_episode_solved"], True), _fmt(r["late_solved"], True),
            _fmt(r["goal_rate"], True) if p else "-", _fmt(r["final_mean_return"]), f"{r['acceptance']:.2f}",
            _fmt(r["cosine"]),
            (f"{p['distinct_goal_paths']} ({p['shortest_found']}/{p['shortest_total']}; "
             f"{p['edge']} edge, {p['safe']} safe)") if p else "-",
        ])
    return [head] + body


def _markdown_table(t: list[list[str]]) -> str:
    lines = ["| " + " | ".join(t[0]) + " |", "|" + "---|" * len(t[0])]
    lines += ["| " + " | ".join(c.replace("|", "/") for c in row) + " |" for row in t[1:]]
    return "\n".join(lines)


def _html_table(t: list[list[str]]) -> str:
    from html import escape

    head = "".join(f"<th>{escape(c)}</th>" for c in t[0])
    body = "".join("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in row) + "</tr>" for row in t[1:])
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def write(rows: list[dict], out: str, *, command: str, sizes: Sizes, seed: int, wall_s: float,
          job: dict | None = None) -> dict:
    """``out/reproduction.md``, ``out/reproduction.html`` and ``out/reproduction.json``."""
    os.makedirs(out, exist_ok=True)
    cl = claims(rows)
    tg = targets(rows, job)
    machine = (f"{platform.machine()}, {os.cpu_count()} cores, {platform.system()}, jax {jax.__version__} "
               f"on {jax.devices()[0].platform}")
    intro = (
        f"Command: `{command}`  \nMachine: {machine}  \nStudy seed: {seed} (the defaults were chosen on "
        f"other seeds, docs/tuning.md; this run's chains use keys split from seed {seed}); {sizes.seeds} independent "
        f"chains per variant; wall time {wall_s / 60:.1f} min.  \n"
        f"Budgets: grids {sizes.grid_budget} env steps per chain (every grid variant gets the same), "
        f"capped at {sizes.max_steps} MH steps: a row whose env steps fall short of the budget hit the cap "
        f"(kernels stuck on one-move episodes); "
        f"cartpole/acrobot the paper's K {sizes.control_steps}. Final policies scored on "
        f"{sizes.eval_episodes} fresh episodes; late draws: up to {sizes.late_policies} accepted points of "
        f"the last half per chain, {sizes.late_episodes} episodes each. Intervals: 90 % (Wilson for "
        f"fractions, Student t over chains for means). 'solved' = mean return of the fresh episodes at the "
        f"model's threshold (cliff -3, gridworld +4: within one move of the shortest path; cartpole 475; "
        f"acrobot -100); 'best episode solved' = the best of those episodes is.")
    claim_t = [["claim of the paper", "our figure (90 % interval)", "verdict"]] + \
        [[c["claim"], c["ours"], c["verdict"]] for c in cl]
    target_t = [["target (the project's, sparse grids)", "our figure", "verdict"]] + \
        [[t["target"], t["ours"], t["verdict"]] for t in tg]
    table = _table(rows)
    md = "\n\n".join([
        "# CAMEO reproduction study", intro, "## The paper's claims", _markdown_table(claim_t),
        "## The project's targets", _markdown_table(target_t),
        "## All variants (grids: every row at the same env-step budget)", _markdown_table(table),
    ]) + "\n"
    style = ("body{font-family:sans-serif;max-width:1400px;margin:auto}table{border-collapse:collapse;"
             "font-size:13px}td,th{border:1px solid #ccc;padding:3px 6px}th{background:#eee}")
    from html import escape

    intro_html = escape(intro).replace("  \n", "<br>")
    html = (f"<!doctype html><html><head><meta charset='utf-8'><title>CAMEO reproduction</title>"
            f"<style>{style}</style></head><body><h1>CAMEO reproduction study</h1>"
            f"<p>{intro_html}</p><h2>The paper's claims</h2>{_html_table(claim_t)}"
            f"<h2>The project's targets</h2>{_html_table(target_t)}"
            f"<h2>All variants</h2>{_html_table(table)}</body></html>")
    paths = {}
    for name, text in (("reproduction.md", md), ("reproduction.html", html),
                       ("reproduction.json", json.dumps(dict(
        rows=jsonable(rows), claims=cl, targets=tg, main_job=jsonable(job),
        meta=dict(command=command, seed=seed, wall_s=wall_s, sizes=jsonable(sizes.__dict__),
                  machine=machine)), indent=1))):
        p = os.path.join(out, name)
        tmp = p + ".tmp"
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, p)
        paths[name] = p
    return paths


GROUPS = ("paper", "default", "ablation", "tempering")


def rewrite(folder: str) -> dict:
    """Write ``reproduction.md``/``.html`` again from ``folder/reproduction.json`` (the rows
    and the main job as measured; for a change in presentation only)."""
    with open(os.path.join(folder, "reproduction.json")) as f:
        data = json.load(f)
    meta = data["meta"]
    sizes = Sizes(**meta["sizes"])
    return write(data["rows"], folder, command=meta["command"], sizes=sizes, seed=meta["seed"],
                 wall_s=meta["wall_s"], job=data.get("main_job"))


def reproduce(out: str, *, quick: bool = False, seed: int = 2026, models_: tuple[str, ...] | None = None,
              groups: tuple[str, ...] = GROUPS, command: str = "cameo-mcmc reproduce",
              progress: bool = True) -> dict:
    """Run the study and write its files; returns their paths. ``groups`` keeps the rows
    whose group starts with one of them ("paper", "default", "ablation")."""
    import sys

    sizes = QUICK if quick else FULL
    names = models_ or ("cartpole", "acrobot", "cliff", "gridworld")
    grids = tuple(n for n in names if n in ("cliff", "gridworld"))
    controls = tuple(n for n in names if n in ("cartpole", "acrobot"))
    t0 = time.perf_counter()
    rows = []
    todo = [v for v in variants(grids, controls) if v.group.startswith(tuple(groups))]
    for i, v in enumerate(todo):
        budget = None
        if v.budget_of is not None:
            ref = [r for r in rows if r["model"] == v.model and r["label"] == v.budget_of]
            budget = ref[0]["env_steps"] // ref[0]["chains"] if ref else None
        rows.append(run_variant(v, sizes, seed, budget))
        if progress:
            r = rows[-1]
            print(f"[{i + 1}/{len(todo)}] {v.model:9} {v.label:55} solved {_fmt(r['solved'], True):18} "
                  f"return {_fmt(r['final_mean_return']):24} {r['wall_s']:.0f} s", file=sys.stderr, flush=True)
    job = None
    if "cliff" in grids and "default" in groups:
        job = main_job(sizes, seed)
        if progress:
            print(f"main job: solved chains per run {job['solved_per_run']}", file=sys.stderr, flush=True)
    return write(rows, out, command=command, sizes=sizes, seed=seed, wall_s=time.perf_counter() - t0, job=job)
