"""``masked_time_mean``: the per-episode mean of a per-step function over the valid steps, the
same whatever the chunking, vmapped or not, and never calling the function on a chunk with no
valid step."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cameo_mcmc.episodes.chunked import masked_time_mean


def _fn(params, x):
    return jnp.sin(x[..., 0] * params["a"]) + x[..., 1] ** 2


def _numpy(params, x, mask):
    vals = np.sin(x[..., 0] * params["a"]) + x[..., 1] ** 2
    return (vals * mask).sum(-1) / np.maximum(mask.sum(-1), 1)


@pytest.mark.parametrize("chunk, max_rows", [(1, None), (3, None), (7, None), (50, None), (4, 6)])
def test_equals_numpys_masked_mean_for_any_chunking(chunk, max_rows):
    """Against numpy on episodes of lengths 0 to H (H = 13 is no multiple of the chunk: the
    padding of the last chunk must not count). Fails on an off-by-one at a chunk's edge, on
    padding counted as steps, or a zero-length episode giving NaN."""
    rng = np.random.default_rng(0)
    E, H = 5, 13
    x = rng.normal(size=(E, H, 2)).astype(np.float32)
    lengths = np.array([0, 1, 6, 12, 13])
    mask = np.arange(H)[None] < lengths[:, None]
    params = {"a": jnp.float32(1.3)}
    got = masked_time_mean(_fn, params, (jnp.asarray(x),), jnp.asarray(mask), chunk, max_rows)
    np.testing.assert_allclose(np.asarray(got), _numpy({"a": 1.3}, x, mask), rtol=1e-5, atol=1e-6)


def test_vmapped_over_chains_equals_each_chain_alone_and_skips_dead_chunks():
    """Under vmap (the chains) each chain's means are its own; and the function runs on no chunk
    where every chain's episodes have ended (counted through a host callback). Fails if the
    custom batching rule mixed chains, or computed both branches of the skip."""
    rng = np.random.default_rng(1)
    B, E, H, c = 3, 2, 20, 5
    x = jnp.asarray(rng.normal(size=(B, E, H, 2)).astype(np.float32))
    mask = jnp.asarray(np.arange(H)[None, None] < np.array([[3, 7], [0, 2], [9, 4]])[..., None])
    params = {"a": jnp.full((B,), 0.7, jnp.float32)}
    calls = []

    def counted(p, xx):
        jax.debug.callback(lambda: calls.append(1))
        return _fn(p, xx)

    batched = jax.jit(jax.vmap(lambda p, xx, m: masked_time_mean(counted, p, (xx,), m, c)))(params, x, mask)
    jax.effects_barrier()
    for b in range(B):
        want = _numpy({"a": 0.7}, np.asarray(x[b]), np.asarray(mask[b]))
        np.testing.assert_allclose(np.asarray(batched[b]), want, rtol=1e-5, atol=1e-6)
    assert len(calls) == 2  # the longest episode has 9 steps: chunks [0, 5) and [5, 10) only, of 4
