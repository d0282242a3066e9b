"""Validation of the kernels' hyperparameters: one-line errors before anything is traced."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cameo_mcmc import models
from cameo_mcmc.kernels import hyperparameters as hp

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=32)


@settings(max_examples=200, deadline=None)
@given(FLOATS)
def test_scalar_checks_accept_exactly_their_ranges(v):
    """Each check accepts a value iff it is in its documented range, and otherwise raises a
    ValueError naming the parameter (a check with an off-by-one boundary, or one that lets
    NaN through because NaN compares False both ways, fails)."""
    cases = [(hp.positive, v > 0 and math.isfinite(v)), (hp.discount, 0 < v <= 1),
             (hp.unit_interval, 0 <= v <= 1), (hp.scale, v > 0 and math.isfinite(v))]
    for check, ok in cases:
        if ok:
            assert check("x", v) == pytest.approx(v)
        else:
            with pytest.raises(ValueError, match="x"):
                check("x", v)


@pytest.mark.parametrize("value, ok", [
    (1, True), (np.int64(3), True), (0, False), (-2, False), (True, False), (2.0, False), ("3", False)])
def test_count(value, ok):
    """A count is an integer >= 1; a bool or a float is not one (True would pass as 1)."""
    if ok:
        assert hp.count("n", value) == int(value)
    else:
        with pytest.raises(ValueError, match="n must be an integer >= 1"):
            hp.count("n", value)


def test_scale_as_vector_and_matrix():
    """A vector of positive scales or a non-singular square scale matrix passes; a vector with
    a zero, a singular, non-square or 3-D array, or a string fails naming sigma."""
    np.testing.assert_array_equal(hp.scale("sigma", [0.1, 0.2]), [0.1, 0.2])
    assert hp.scale("sigma", np.eye(3)).shape == (3, 3)
    for bad in ([0.1, 0.0], [[1.0, 2.0], [2.0, 4.0]], np.ones((2, 3)), np.ones((2, 2, 2)), "big"):
        with pytest.raises(ValueError, match="sigma"):
            hp.scale("sigma", bad)


def test_merge_and_resolve():
    """Unknown names are refused with the allowed list; None keeps the model's default; the
    shared four are validated (a typo in a hyperparameter must not be silently ignored)."""
    with pytest.raises(ValueError, match="unknown hyperparameter"):
        hp.merge({}, {"sigmaa": 1.0}, ("sigma",), "pm")
    model = models.get("gridworld")
    h = hp.resolve(model.defaults, {"sigma": None, "num_episodes": 3}, ("sigma", "temperature", "num_episodes", "gamma"), "pm")
    assert h["sigma"] == model.defaults["sigma"] and h["num_episodes"] == 3
    with pytest.raises(ValueError, match="gamma"):
        hp.resolve(model.defaults, {"gamma": 2.0}, ("sigma", "temperature", "num_episodes", "gamma"), "pm")
