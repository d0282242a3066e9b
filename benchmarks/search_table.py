"""Our kernels and evosax's ES side by side on one task: the search table in docs/search.md.

    pip install -c constraints.txt -e '.[peers]'
    python benchmarks/search_table.py cartpole --seeds 31 32 33 34 35 36 37 38 --out docs/search.md

Per seed: one run of each of our kernels (``--chains`` chains, each chain at the env-step
budget of one chain at the paper's K, ``search_probe.run``) and one run of each peer (that same
budget a run, ``peers.run``). The same env, 1 x 8 policy vector, ``rollout`` and scoring: the
final policy (a chain's last position, an ES's mean) on 100 fresh episodes, and the env steps
to the first solve from 100-episode checks not counted in the budget (every 25 MH steps for a
chain, every 5 generations for an ES). Rows: the model's default kernel, the paper's MCwM
(preset "paper": N = 20, T = 1), CMA-ES, OpenES, SimpleGA. Intervals: 90 %, Wilson for
fractions, Student t over runs for means. Appends the table (dated, with this command) to
``--out``.
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import peers  # noqa: E402
import search_probe  # noqa: E402

from cameo_mcmc import models  # noqa: E402
from cameo_mcmc.diagnostics.behaviour import count_shortest_paths, greedy_path  # noqa: E402
from cameo_mcmc.study.statistics import mean_interval, wilson  # noqa: E402

# a chain's (or an ES run's) env steps: the paper's K of MCwM on the control tasks, the
# reproduction study's grid budgets (docs/reproduction.md)
BUDGETS = {"cartpole": 1_400_000, "acrobot": 3_000_000, "cliff": 4_000_000, "gridworld": 400_000}


def ours(name: str, preset: str, seed: int, chains: int, budget: int) -> dict:
    model = models.get(name, preset=preset)
    d = model.defaults
    kernel = d.get("kernel", "cameo") if preset == "default" else "mcwm"  # Model.algorithm's default
    extra = {k: d[k] for k in ("utility",) if k in d and kernel in ("pm", "mcwm", "de", "langevin")}
    r = search_probe.run(model, kernel, d["num_episodes"], d["temperature"], chains, budget, seed, **extra)
    return dict(runs_solved=[r["solved"]], chains=chains, returns=[r["ret"]], first=list(r["first"]),
                paths=list(r["goal_paths"]),
                label=f"{kernel}, {extra.get('utility', 'mean-exp')} utility, N = {d['num_episodes']}, "
                      f"T = {d['temperature']:g}" + (f", correlation {d['correlation']:g}"
                                                     if kernel in ("pm", "langevin") and d.get("correlation")
                                                     else "")
                      + f" ({preset} preset)")


def peer(name: str, model_name: str, seed: int, budget: int) -> dict:
    model = models.get(model_name)
    r = peers.run(model, name, seed, budget, 5, 5, 0.35)
    paths = []
    if r["solved"] and model_name in ("cliff", "gridworld"):
        paths = [tuple(int(c) for c in greedy_path(model.env, model.policy, r["theta"]))]
    return dict(runs_solved=[int(r["solved"])], chains=1, returns=[r["ret"]], paths=paths,
                first=[np.nan if r["first"] is None else r["first"]], label=f"evosax {name}")


def merge(rows: list[dict]) -> dict:
    out = dict(rows[0])
    for k in ("runs_solved", "returns", "first", "paths"):
        out[k] = [x for r in rows for x in r[k]]
    return out


def table(name: str, results: list[dict], seeds: list[int], budget: int, chains: int) -> str:
    grid = name in ("cliff", "gridworld")
    paths_head = " distinct goal paths of the solved final policies (shortest) |" if grid else ""
    lines = [f"| {name}: method | runs | solved (final policy) | runs with >= 7 of 8 solved | "
             f"mean final return | median env steps to the first solve |{paths_head}",
             "|---|---|---|---|---|---|" + ("---|" if grid else "")]
    shortest_moves = None
    if grid:
        env = models.get(name).env
        shortest_moves = count_shortest_paths(env)[0]
    for r in results:
        n_units = r["chains"] * len(seeds)
        k = sum(r["runs_solved"])
        _, lo, hi = wilson(k, n_units)
        if r["chains"] > 1:
            ok = sum(s >= int(np.ceil(7 / 8 * r["chains"])) for s in r["runs_solved"])
            runs_ok = f"{ok} of {len(seeds)}"
        else:
            runs_ok = "—"
        m, mlo, mhi = mean_interval(np.asarray(r["returns"]))
        f = np.asarray(r["first"], float)
        hit = np.isfinite(f)
        first = f"{np.median(f[hit]) / 1e6:.2f}M ({hit.sum()} of {len(f)})" if hit.any() else "none"
        unit = "chains" if r["chains"] > 1 else "runs"
        lines.append(f"| {r['label']} | {len(seeds)} × {r['chains']} | {k}/{n_units} {unit}, {k / n_units:.0%} "
                     f"[{lo:.0%}, {hi:.0%}] | {runs_ok} | {m:.1f} [{mlo:.1f}, {mhi:.1f}] | {first} |"
                     + (f" {len(set(r['paths']))} ({len({p for p in r['paths'] if len(p) - 1 == shortest_moves})}) |"
                        if grid else ""))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", choices=sorted(BUDGETS))
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(31, 39)))
    ap.add_argument("--chains", type=int, default=8)
    ap.add_argument("--peers", nargs="*", default=list(peers.PEERS), choices=list(peers.PEERS))
    ap.add_argument("--presets", nargs="+", default=["default", "paper"], choices=["default", "paper"],
                    help="our rows: the model's default kernel, the paper's MCwM")
    ap.add_argument("--out", default=None, help="append the table to this markdown file")
    args = ap.parse_args(argv)
    budget = BUDGETS[args.model]
    results = []
    for preset in args.presets:
        rows = [ours(args.model, preset, s, args.chains, budget) for s in args.seeds]
        results.append(merge(rows))
        print(f"{results[-1]['label']}: chains solved per run {results[-1]['runs_solved']}", flush=True)
    for name in args.peers:
        results.append(merge([peer(name, args.model, s, budget) for s in args.seeds]))
        print(f"evosax {name}: solved per run {results[-1]['runs_solved']}", flush=True)
    text = table(args.model, results, args.seeds, budget, args.chains)
    print(text)
    if args.out:
        command = "python benchmarks/search_table.py " + " ".join(argv if argv is not None else sys.argv[1:])
        with open(args.out, "a") as f:
            f.write(f"\n## {args.model}, {budget / 1e6:.1f}M env steps a chain or a run "
                    f"({datetime.date.today().isoformat()}, seeds {args.seeds[0]}–{args.seeds[-1]})\n\n"
                    f"`{command}`\n\n{text}\n")


if __name__ == "__main__":
    main()
