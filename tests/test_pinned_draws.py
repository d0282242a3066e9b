"""The same key gives the same draws as the pinned file (``tests/pinned_draws.py`` wrote it).

Catches a change of behaviour hidden in a refactoring: a key split moved, a stream renamed,
an acceptance decision or a proposal changed, a kernel wired to the wrong estimator."""

import numpy as np
import pytest

from pinned_draws import CASES, PATH, draws


@pytest.mark.parametrize("name", list(CASES))
def test_draws_equal_the_pinned_ones(name):
    """Every MH decision is the pinned one and the positions agree to float32 rounding."""
    pinned = np.load(PATH)
    got = draws(name)
    np.testing.assert_array_equal(got["is_accepted"], pinned[f"{name}/is_accepted"])
    np.testing.assert_allclose(got["positions"], pinned[f"{name}/positions"], rtol=1e-5, atol=1e-6)
