"""The layer contract (``pyproject.toml``'s ``[tool.importlinter]``, docs/design.md): nothing
in the library imports a layer above it, and no package's modules import each other in a cycle.

import-linter reads the package as it is installed, with ``models/`` and ``diagnostics/``
inside ``cameo_mcmc/``; the test lays the tree out that way in a temporary folder."""

import os
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LINT = shutil.which("lint-imports", path=os.path.dirname(sys.executable)) or shutil.which("lint-imports")


def _installed_layout(tmp_path) -> str:
    site = tmp_path / "site"
    shutil.copytree(os.path.join(ROOT, "cameo_mcmc"), site / "cameo_mcmc",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for sub in ("models", "diagnostics"):
        shutil.copytree(os.path.join(ROOT, sub), site / "cameo_mcmc" / sub,
                        ignore=shutil.ignore_patterns("__pycache__"))
    return str(site)


def _lint(site: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": site}
    return subprocess.run([LINT, os.path.join(ROOT, "pyproject.toml"), "--no-cache"], cwd=site, env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.skipif(LINT is None, reason="import-linter is in the test extra")
def test_layers_hold_and_a_planted_upward_import_breaks_them(tmp_path):
    """The contracts are kept by the tree as it is, and broken by one upward import planted
    in a kernel (a kernel reaching into the reports: the bug the layering exists to stop)."""
    site = _installed_layout(tmp_path)
    kept = _lint(site)
    assert kept.returncode == 0, kept.stdout[-3000:] + kept.stderr[-2000:]
    assert "2 kept, 0 broken" in kept.stdout
    target = os.path.join(site, "cameo_mcmc", "kernels", "acceptance.py")
    with open(target, "a") as f:
        f.write("\nfrom cameo_mcmc.diagnostics import summary  # noqa: E402,F401  planted\n")
    broken = _lint(site)
    assert broken.returncode != 0
    assert "cameo_mcmc.kernels.acceptance -> cameo_mcmc.diagnostics.summary" in broken.stdout
