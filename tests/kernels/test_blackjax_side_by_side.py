"""The README's side-by-side script: one function drives ``blackjax.rmh`` on a density and our
exact pseudo-marginal kernel on a noisy unbiased estimate of it; both recover N(0, I)."""

import re
from pathlib import Path

import arviz as az
import numpy as np

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_script_runs_blackjax_and_our_kernel_alike():
    """Both chains' second moments match N(0, I)'s within 4 MCSE (ArviZ's ESS). Fails if our
    kernel's init/step did not take BlackJAX's calling convention, or if the exact kernel were
    biased by the noise (MCwM's inflates the variance: docs/usage.md)."""
    block = re.search(r"The same script drives BlackJAX's kernels and ours.*?```python\n(.*?)```",
                      README.read_text(), re.S).group(1)
    ns = {}
    exec(compile(block, "README.md", "exec"), ns)
    for name in ("rmh", "pm"):
        x = np.asarray(ns[name])[2000:]  # [draw, 2]
        for d in range(2):
            sq = x[:, d] ** 2
            ess = float(az.ess(sq[None, :]))
            mcse = sq.std() / np.sqrt(ess)
            assert abs(sq.mean() - 1.0) < 4 * mcse, (name, d, sq.mean(), mcse)
