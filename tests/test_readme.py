"""README.md's python blocks, run in order in one namespace as a reader pastes them into one
session: a block that uses a name no earlier block defines, an API that drifted, or a result
paired with the wrong model fails here. The default suite runs them at the smaller sizes of
``SMALL`` (each replaced text must be in the README as written); ``-m slow`` runs them as written.
"""

from __future__ import annotations

import pathlib
import re

import numpy as np
import pytest

README = __import__("pathlib").Path(__file__).parents[1] / "README.md"

# the README's text -> the default suite's (every block runs; only the sizes shrink)
SMALL = {
    "num_chains=8, num_steps=1000)": "num_chains=2, num_steps=20)",
    "20_000)": "200)",
    "explore_steps=2000)\nresult = cm.sample(algo, jax.random.key(0), num_chains=4, num_steps=8000)":
        "explore_steps=20)\nresult = cm.sample(algo, jax.random.key(0), num_chains=2, num_steps=40)",
    "paper_run = cm.sample(algo, jax.random.key(1), num_chains=4, num_steps=200)":
        "paper_run = cm.sample(algo, jax.random.key(1), num_chains=2, num_steps=10)",
    "num_chains=4, num_steps=3000)": "num_chains=2, num_steps=20)",
    "cm.smc(pendulum, num_particles=32)": "cm.smc(pendulum, num_particles=8, max_levels=3)",
}


def python_blocks(text: str) -> list[str]:
    """The ```python blocks of a markdown text, in order."""
    return re.findall(r"```python\n(.*?)```", text, re.S)


def run_blocks(text: str, small: dict | None = None) -> dict:
    """Execute every python block of ``text`` in order in one namespace (after ``small``'s
    replacements, each of which must match) and return the namespace."""
    for old, new in (small or {}).items():
        if old not in text:
            raise AssertionError(f"the README no longer has {old!r}: update SMALL with it")
        text = text.replace(old, new)
    ns: dict = {}
    for i, block in enumerate(python_blocks(text)):
        exec(compile(block, f"README.md python block {i + 1}", "exec"), ns)
    return ns


def test_a_planted_error_in_a_block_fails():
    """A later block that reads a name only a reader's own session would have fails, and one
    that reads an earlier block's name runs (fails if the blocks ran each in a fresh namespace,
    or if an error inside one were swallowed)."""
    fine = "```python\nx = 2\n```\ntext\n```python\ny = x + 1\n```\n"
    assert run_blocks(fine)["y"] == 3
    with pytest.raises(NameError, match="log_estimate_fn"):
        run_blocks(fine + "```python\npm = log_estimate_fn(1)\n```\n")
    with pytest.raises(AssertionError, match="update SMALL"):
        run_blocks(fine, {"x = 3": "x = 1"})


def _check(ns: dict) -> None:
    """What the blocks promise: the kernels moved, the SMC run has its populations, the last
    block's network policy reloads for gymnasium's observations."""
    assert np.asarray(ns["info"].is_accepted).shape == ()
    assert ns["paper_run"].final_state.curiosity is not None
    assert ns["idata"].posterior.attrs["model"] == "my-car"  # the last block's, paired with its model
    assert ns["run"].positions.shape[0] == 2
    result, best = ns["result"], ns["best"]
    assert result.positions.shape[:2] == (4, 100)
    assert np.asarray(result.infos.is_accepted).mean() > 0.02  # the 99-parameter network's chains move
    assert best(np.array([-0.5, 0.0], np.float32)) in (0, 1, 2)


def test_the_readme_runs_in_order(tmp_path, monkeypatch):
    """Every python block at the default suite's sizes (``SMALL``)."""
    pytest.importorskip("gymnax")
    pytest.importorskip("flax")
    monkeypatch.chdir(tmp_path)  # the blocks write runs/x/
    ns = run_blocks(README.read_text(), SMALL)
    _check(ns)
    assert (tmp_path / "runs" / "x" / "report.html").stat().st_size > 1000


@pytest.mark.slow
def test_the_readme_runs_in_order_as_written(tmp_path, monkeypatch):
    """Every python block as written (minutes)."""
    pytest.importorskip("gymnax")
    pytest.importorskip("flax")
    monkeypatch.chdir(tmp_path)
    _check(run_blocks(README.read_text()))


def test_the_readme_stays_short():
    """At most 200 lines and no line over 120 characters outside code (table rows included): fails
    when a results row or a paragraph grows into the wall of text a newcomer skips."""
    text = README.read_text().splitlines()
    assert len(text) <= 200, len(text)
    code, long = False, []
    for i, line in enumerate(text, 1):
        if line.startswith("```"):
            code = not code
        elif not code and len(line) > 120:
            long.append(i)
    assert not long, long


def test_benchmarks_readme_indexes_every_script():
    """Every script under benchmarks/ (studies/ included) has its row in benchmarks/README.md,
    and every row names a script that exists: fails when a script is added or moved without its
    index (the docs cite them by path)."""
    root = pathlib.Path(__file__).parents[1] / "benchmarks"
    text = (root / "README.md").read_text()
    scripts = {str(p.relative_to(root)) for p in root.rglob("*.py")}
    rows = set(re.findall(r"^\| `([\w/]+\.py)`", text, flags=re.M))
    assert scripts - rows == set()
    assert rows - scripts == set()
