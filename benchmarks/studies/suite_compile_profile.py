"""Where the test suite's time goes: XLA compiles, lowering, tracing, or the rest, per test.

A pytest plugin (``-p suite_compile_profile``, with ``benchmarks`` on ``PYTHONPATH``) that listens
to ``jax.monitoring``'s compile events around each test's call and appends one JSON line per test
to ``SUITE_PROFILE_OUT`` (default ``suite-profile.jsonl``); run as a script it summarises a file::

    rm -f /tmp/prof.jsonl; JAX_COMPILATION_CACHE_DIR=$(mktemp -d) SUITE_PROFILE_OUT=/tmp/prof.jsonl \\
        PYTHONPATH=benchmarks python -m pytest -p suite_compile_profile tests/kernels
    python benchmarks/suite_compile_profile.py /tmp/prof.jsonl

Columns: ``wall`` (the test's call), ``compile`` (XLA backend compiles, with their count
``programs``), ``lower`` (jaxpr to MLIR), ``trace`` (Python to jaxpr), and ``rest`` (running the
programs, Python, subprocesses). An empty compilation cache gives the cold figures; a persistent
cache hit still traces and lowers. A fixture's setup is a row of its own (``[setup]``, when over 50 ms); subprocesses' compiles are not counted.
"""

from __future__ import annotations

import json
import os
import sys
import time

import pytest

EVENTS = {"/jax/core/compile/backend_compile_duration": "compile",
          "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
          "/jax/core/compile/jaxpr_trace_duration": "trace"}
_totals = {"compile": 0.0, "programs": 0, "lower": 0.0, "trace": 0.0}
_listening = False


def _listen(event: str, duration: float, **_) -> None:
    name = EVENTS.get(event)
    if name is not None:
        _totals[name] += duration
        _totals["programs"] += name == "compile"


def _record(item, phase: str):
    global _listening
    import jax

    if not _listening:
        jax.monitoring.register_event_duration_secs_listener(_listen)
        _listening = True
    before, t0 = dict(_totals), time.perf_counter()
    yield
    row = {k: _totals[k] - before[k] for k in _totals}
    row.update(wall=time.perf_counter() - t0, id=item.nodeid + ("" if phase == "call" else f" [{phase}]"))
    if phase == "call" or row["wall"] > 0.05:
        with open(os.environ.get("SUITE_PROFILE_OUT", "suite-profile.jsonl"), "a") as f:
            f.write(json.dumps(row) + "\n")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item):
    yield from _record(item, "setup")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    yield from _record(item, "call")


def main(path: str, top: int = 25) -> None:
    rows = [json.loads(line) for line in open(path)]
    for r in rows:
        r["rest"] = r["wall"] - r["compile"] - r["lower"] - r["trace"]
    keys = ("wall", "compile", "lower", "trace", "rest")
    print(f"{len(rows)} tests, worker-seconds: " + ", ".join(f"{k} {sum(r[k] for r in rows):.0f}" for k in keys)
          + f"; {sum(r['programs'] for r in rows)} programs compiled")
    print(" ".join(f"{k:>7}" for k in keys) + " programs test")
    for r in sorted(rows, key=lambda r: -r["wall"])[:top]:
        print(" ".join(f"{r[k]:7.1f}" for k in keys) + f" {r['programs']:8d} {r['id']}")


if __name__ == "__main__":
    main(*sys.argv[1:2], *(int(a) for a in sys.argv[2:3]))
