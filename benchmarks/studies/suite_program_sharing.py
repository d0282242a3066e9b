"""How many of the suite's sampling programs differ only in floating-point constants.

A pytest plugin (``-p suite_program_sharing``, with ``benchmarks`` on ``PYTHONPATH``): every
program ``cm.sample`` compiles (``sampling.driver``'s scan) is lowered once more to StableHLO
text, and two hashes are kept per program: of the text, and of the text with every float32
constant replaced by one placeholder. Programs that share the second hash but not the first
differ only in constants (sigma, T, mu, an env's parameters baked into the program): passing
those as traced arguments would let them share one compile; shapes (chains, steps, episodes)
and structure (the kernel, its options) stay distinct either way. At the end of the session it
prints the counts, and appends one JSON line a program to ``SUITE_PROGRAMS_OUT`` if set::

    PYTHONPATH=benchmarks python -m pytest -p suite_program_sharing -n0 tests/kernels tests/sampling

Run with ``-n0``: the counts are per process. The extra lowering costs a second or two a program.
"""

from __future__ import annotations

import hashlib
import json
import os
import re

import pytest

FLOAT_CONSTANT = re.compile(r"stablehlo\.constant dense<[^>]*> : tensor<([0-9x]*)f32>")
_programs: list[dict] = []
_current = {"test": None}


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _record(jitted, args, kwargs) -> None:
    text = jitted.lower(*args, **kwargs).as_text()
    stripped = FLOAT_CONSTANT.sub(lambda m: f"stablehlo.constant FLOAT : tensor<{m.group(1)}f32>", text)
    _programs.append({"test": _current["test"], "full": _digest(text), "no_floats": _digest(stripped),
                      "lines": text.count("\n")})


def pytest_configure(config):
    from cameo_mcmc.sampling import driver

    original = driver._compiled

    def compiled(run, key):
        jitted = original(run, key)
        if getattr(jitted, "_sharing_recorded", False):
            return jitted

        class Recorded:  # the first call of each program lowers it once more, for the hashes
            _sharing_recorded = True

            def __init__(self):
                self.seen = False

            def __call__(self, *args, **kwargs):
                if not self.seen:
                    self.seen = True
                    _record(jitted, args, kwargs)
                return jitted(*args, **kwargs)

            def __getattr__(self, name):
                return getattr(jitted, name)

        wrapped = Recorded()
        driver._COMPILED[key] = wrapped
        return wrapped

    driver._compiled = compiled


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _current["test"] = item.nodeid
    yield


def pytest_sessionfinish(session, exitstatus):
    if not _programs:
        return
    full = {p["full"] for p in _programs}
    no_floats = {p["no_floats"] for p in _programs}
    print(f"\nsampling programs: {len(_programs)} lowered, {len(full)} distinct, "
          f"{len(no_floats)} distinct once float constants are ignored")
    out = os.environ.get("SUITE_PROGRAMS_OUT")
    if out:
        with open(out, "a") as f:
            for p in _programs:
                f.write(json.dumps(p) + "\n")
