"""The environment base: concrete actions are checked, traced ones are not; gymnasium's
TimeLimit rule; a deterministic reset ignores its uniforms."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cameo_mcmc import envs
from cameo_mcmc.envs.base import is_concrete


def test_check_action_refuses_concrete_bad_actions_and_lets_traced_ones_through():
    """A concrete action outside {0..A-1} or of a float dtype is one clear error naming the env;
    under jit the check must not run (it would force a device round trip or fail on a tracer).
    Fails if the range were off by one or the float check missing (1.5 would index as 1)."""
    env = envs.make("cliff")
    env.check_action(np.int32(3))
    for bad, match in ((4, r"\[0, 3\]"), (-1, r"\[0, 3\]"), (np.float32(1.5), "dtype"), (np.array([0, 5]), "5")):
        with pytest.raises(ValueError, match=match):
            env.check_action(bad)
    seen = []
    jax.jit(lambda a: (seen.append(is_concrete(a)), env.check_action(a), a)[-1])(jnp.int32(9))
    assert seen == [False]


def test_truncation_is_gymnasiums_time_limit_and_the_grid_reset_is_deterministic():
    """``_truncated(t)`` is True from ``max_steps`` steps on (TimeLimit's ``>=``), never before;
    a deterministic reset consumes no uniforms and gives the same start whatever they are."""
    env = envs.make("gridworld")
    assert not bool(env._truncated(jnp.int32(env.max_steps - 1))) and bool(env._truncated(jnp.int32(env.max_steps)))
    assert env.reset_uniforms == 0
    (o1, s1), (o2, s2) = env.reset_from_uniforms(jnp.zeros(0)), env.reset(jax.random.key(5))
    np.testing.assert_array_equal(np.asarray(o1), np.asarray(o2))
    assert int(s1.index) == int(s2.index)
