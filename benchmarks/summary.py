"""Headline figures of the benchmarks, gathered by ``cameo-mcmc bench`` into one table.

A benchmark run with ``--summary FILE`` appends one JSON line per headline figure to FILE;
``bench`` prints them all after the run, with the goal each figure is held to.
"""

from __future__ import annotations

import json


def record(path: str | None, figure: str, value: float, unit: str = "x", goal: str = "") -> None:
    if not path:
        return
    with open(path, "a") as f:
        f.write(json.dumps({"figure": figure, "value": float(value), "unit": unit, "goal": goal}) + "\n")


def table(path: str) -> str:
    rows = []
    with open(path) as f:
        for line in f:
            if line.strip():
                rows.append(json.loads(line))
    width = max([len(r["figure"]) for r in rows] + [6])
    out = [f"{'figure':{width}} {'measured':>12}  goal", "-" * (width + 26)]
    for r in rows:
        v = r["value"]
        text = (f"{v:.3g} st/s" if r["unit"] == "st/s" else f"{v:.2f}" if r["unit"] == "ratio"
                else f"{v:.2f}x" if v < 10 else f"{v:.0f}x")
        out.append(f"{r['figure']:{width}} {text:>12}  {r['goal']}")
    return "\n".join(out)


if __name__ == "__main__":
    import sys

    print(table(sys.argv[1]))
