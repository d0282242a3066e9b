"""The study's files: ``reproduction.md``, ``.html`` and ``.json`` (each written atomically)."""

from __future__ import annotations

import json
import os
import platform

import jax

from cameo_mcmc.files import atomic_write, jsonable

from .claims import claims, fmt, targets
from .variants import CAMEO_DEFAULT, Sizes, variants

# the labels of rows renamed since: files written before rows had ids
LEGACY_IDS = {"exact PM, default preset (the main job's kernel; lambda = 0)": "pm-default",
              "CAMEO, default preset (lambda = 1, standardised L)": CAMEO_DEFAULT}


def _table(rows: list[dict]) -> list[list[str]]:
    head = ["model", "group", "variant", "kernel", "MH steps", "env steps (all chains)", "solved (chains)",
            "best episode solved", "late draws solved", "goal reached (final)", "final mean return",
            "acceptance", "cosine", "goal paths (shortest/of)"]
    body = []
    for r in rows:
        p = r.get("paths")
        body.append([
            r["model"], r["group"], r["label"], r["kernel"], str(r["mh_steps"]), f"{r['env_steps']:,}",
            fmt(r["solved"], True), fmt(r["best_episode_solved"], True), fmt(r["late_solved"], True),
            fmt(r["goal_rate"], True) if p else "-", fmt(r["final_mean_return"]), f"{r['acceptance']:.2f}",
            fmt(r["cosine"]),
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
    data = json.dumps(dict(rows=jsonable(rows), claims=cl, targets=tg, main_job=jsonable(job),
                           meta=dict(command=command, seed=seed, wall_s=wall_s, sizes=jsonable(sizes.__dict__),
                                     machine=machine)), indent=1)
    paths = {}
    for name, text in (("reproduction.md", md), ("reproduction.html", html), ("reproduction.json", data)):
        paths[name] = atomic_write(os.path.join(out, name), lambda tmp, text=text: _write_text(tmp, text),
                                   os.path.splitext(name)[1])
    return paths


def _write_text(path: str, text: str) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)


def rewrite(folder: str) -> dict:
    """Write ``reproduction.md``/``.html`` again from ``folder/reproduction.json`` (the rows
    and the main job as measured; for a change in presentation only)."""
    with open(os.path.join(folder, "reproduction.json")) as f:
        data = json.load(f)
    meta = data["meta"]
    sizes = Sizes(**meta["sizes"])
    ids = {v.label: v.id for v in variants()} | LEGACY_IDS
    for r in data["rows"]:  # files written before rows had ids: the id of the row's label
        r.setdefault("id", ids.get(r["label"]))
    return write(data["rows"], folder, command=meta["command"], sizes=sizes, seed=meta["seed"],
                 wall_s=meta["wall_s"], job=data.get("main_job"))
