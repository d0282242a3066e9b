"""The paper's claims and the project's targets, each with our figure and a verdict."""

from __future__ import annotations

import numpy as np

from cameo_mcmc import models

from .variants import CAMEO_DEFAULT, CAMEO_PAPER, MCWM_DEFAULT, MCWM_PAPER, PM_AT_PT, PT_PM, default_id


def targets(rows: list[dict], job: dict | None) -> list[dict]:
    """The project's targets for the sparse grids, each with our figure and met / not met."""
    out = []

    def add(target, ours, met):
        out.append(dict(target=target, ours=ours, verdict="met" if met else "not met"))

    if job is not None:
        add(f"`cameo-mcmc run cliff` ({job['kernel']}, {job['chains']} chains x {job['steps']} steps): "
            ">= 3 of 4 chains solved",
            f"{sum(k >= 3 for k in job['solved_per_run'])} of {len(job['solved_per_run'])} runs "
            f"(solved chains per run {job['solved_per_run']}; chains solved {fmt(job['chain_solved'], True)}; "
            f"wall {np.mean(job['wall_s']):.0f} s per run, compilation included)",
            job["runs_meeting"][0] >= 0.5)
    g = find(rows, "gridworld", CAMEO_DEFAULT)
    if g is not None:
        add("gridworld: >= 75 % of late retained draws solve (8 chains)", fmt(g["late_solved"], True),
            g["late_solved"][0] >= 0.75)
        add("gridworld: greedy paths of retained policies cover >= 6 of the 8 shortest paths",
            f"{g['paths']['shortest_found']} of {g['paths']['shortest_total']}", g["paths"]["shortest_found"] >= 6)
    c = find(rows, "cliff", CAMEO_DEFAULT)
    if c is not None:
        add("cliff: among goal-reaching retained policies, the edge path and a safe path both appear",
            f"{c['paths']['edge']} edge, {c['paths']['safe']} safe distinct goal paths (lengths {c['paths']['lengths']})",
            c["paths"]["edge"] >= 1 and c["paths"]["safe"] >= 1)
    cp = (find(rows, "cartpole", default_id("cartpole")) if "kernel" in models.get("cartpole").defaults
          else None) or find(rows, "cartpole", MCWM_DEFAULT) or find(rows, "cartpole", MCWM_PAPER)
    if cp is not None:
        k = int(round(cp["solved"][0] * cp["chains"]))
        add(f"cartpole: >= 7 of 8 chains solved at the paper's env-step budget ({cp['label']})",
            f"{k} of {cp['chains']}", k >= 7)
    pt = find(rows, "cliff", PT_PM)
    if pt is not None:
        k = int(round(pt["solved"][0] * pt["chains"]))
        one = find(rows, "cliff", PM_AT_PT)
        beside = "" if one is None else (f"; single-temperature exact PM at the same budget and T: "
                                         f"{int(round(one['solved'][0] * one['chains']))} of {one['chains']}")
        add(f"cliff: pt-pm solves >= 7 of 8 chains ({pt['env_steps'] // pt['chains'] / 1e6:.0f}M env "
            f"steps a chain, adaptation included)", f"{k} of {pt['chains']}{beside}", k >= 7)
    ac = (find(rows, "acrobot", default_id("acrobot")) if "kernel" in models.get("acrobot").defaults
          else None) or find(rows, "acrobot", MCWM_PAPER)
    if ac is not None:
        add(f"acrobot: mean final return over 8 chains >= -80 at the paper's env-step budget ({ac['label']})",
            fmt(ac["final_mean_return"]), ac["final_mean_return"][0] >= -80)
    return out


def fmt(t, pct=False) -> str:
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


def find(rows, model, vid):
    """The row of ``model`` with the variant id ``vid`` (None if the study did not run it)."""
    for r in rows:
        if r["model"] == model and r.get("id") == vid:
            return r
    return None


def claims(rows: list[dict]) -> list[dict]:
    """Each claim of the paper with our figure and a verdict."""
    out = []
    for name, vid, test in (
        ("cartpole", MCWM_PAPER, "solved"),
        ("cartpole", MCWM_DEFAULT, "solved"),
        ("acrobot", MCWM_PAPER, "return"),
    ):
        r = find(rows, name, vid)
        if r is None:
            continue
        if test == "solved":
            p, lo, hi = r["solved"]
            verdict = "reproduced" if lo >= 0.5 else ("partly" if hi >= 0.5 else "not reproduced")
            out.append(dict(claim=f"Cartpole is solved by MCwM at K = {r['mh_steps']} (Sec. V-A; {r['preset']} preset)",
                            ours=f"{fmt(r['solved'], True)} of chains solved (mean of 100 episodes >= 475)",
                            verdict=verdict))
        else:
            m, lo, hi = r["final_mean_return"]
            verdict = "reproduced" if lo >= -80 else ("within the interval" if hi >= -80 else "not reproduced")
            out.append(dict(claim=f"Acrobot: MCwM converges to a mean return of -80 at K = {r['mh_steps']} (Sec. V-A)",
                            ours=f"final mean return {fmt(r['final_mean_return'])}",
                            verdict=verdict))
    for g in ("cliff", "gridworld"):
        for preset in ("paper", "default"):
            c = find(rows, g, CAMEO_PAPER if preset == "paper" else CAMEO_DEFAULT)
            m = find(rows, g, MCWM_PAPER if preset == "paper" else MCWM_DEFAULT)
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
                ours=f"solved chains CAMEO {fmt(c['solved'], True)} vs MCwM {fmt(m['solved'], True)}; "
                     f"late draws solved {fmt(c['late_solved'], True)} vs {fmt(m['late_solved'], True)}",
                verdict=verdict))
            mc, lo_c, hi_c = c["cosine"]
            mm, lo_m, hi_m = m["cosine"]
            verdict = ("reproduced" if np.isfinite(hi_c) and np.isfinite(lo_m) and hi_c < lo_m
                       else "not reproduced" if np.isfinite(mc) and np.isfinite(mm) and mc >= mm else "unclear")
            out.append(dict(
                claim=f"{g}: CAMEO's retained theta are less correlated than MCwM's ({preset} preset)",
                ours=(f"mean pairwise cosine of the retained theta within a chain, CAMEO "
                      f"{fmt(c['cosine'])} vs MCwM {fmt(m['cosine'])}"),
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
