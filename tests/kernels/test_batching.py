"""``batching.when_any``: a cond that vmap keeps a skip."""

import jax
import jax.numpy as jnp
import numpy as np

from cameo_mcmc.kernels.batching import when_any


def _branches(calls):
    def expensive(x, y):
        jax.debug.callback(lambda: calls.append(1))
        return x * 2.0 + y, jnp.sum(x)

    def cheap(x, y):
        return x, jnp.float32(-1.0)

    return expensive, cheap


def test_values_match_cond_under_vmap_and_nested_vmap():
    """Each element takes its own branch's value. Fails if the batched rule returned the true
    branch for every element once any needed it, or mixed up the batch axes when nested."""
    calls = []
    t, f = _branches(calls)
    x = jnp.arange(12.0).reshape(3, 4, 1) * jnp.ones((3, 4, 2))
    y = jnp.float32(0.5)  # unbatched operand
    pred = (jnp.arange(12).reshape(3, 4) % 5) == 0
    got = jax.vmap(jax.vmap(lambda p, x: when_any(p, t, f, x, y)))(pred, x)
    want = jax.vmap(jax.vmap(lambda p, x: jax.lax.cond(p, t, f, x, y)))(pred, x)
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(when_any(True, t, f, x[0, 0], y)[0], x[0, 0] * 2.0 + 0.5)


def test_true_branch_is_skipped_when_no_element_needs_it():
    """The point of the helper: a plain vmapped cond computes both branches (the callback
    runs), when_any does not. Fails if the rule fell back to a select."""
    calls = []
    t, f = _branches(calls)
    x = jnp.ones((8, 3))
    run = jax.jit(jax.vmap(lambda p, x: when_any(p, t, f, x, x)))
    jax.block_until_ready(run(jnp.zeros(8, bool), x))
    assert calls == []
    jax.block_until_ready(run(jnp.zeros(8, bool).at[3].set(True), x))
    assert len(calls) >= 1
    calls.clear()
    plain = jax.jit(jax.vmap(lambda p, x: jax.lax.cond(p, t, f, x, x)))
    jax.block_until_ready(plain(jnp.zeros(8, bool), x))
    assert len(calls) >= 1  # the select computes the expensive branch anyway
