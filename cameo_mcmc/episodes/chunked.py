"""Per-episode means over the valid steps of padded ``[episode, time]`` batches, skipping
time chunks where no episode of any chain is alive.

Episodes are stored padded to ``max_steps`` (static shapes), and for near-random policies
most of a CartPole batch is padding; an expensive per-step function (the curiosity
network, 2.4k FLOPs per transition) must not be paid there. Time is cut into chunks, each
a ``lax.cond`` that skips the chunk when its mask is empty. Under ``vmap`` over chains the
predicate would be batched and the ``cond`` would compute both branches, so (as in
``rollout``) ``custom_vmap`` moves the chain axis inside: the test is over all chains.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

from ..envs.base import Array


def masked_time_mean(fn: Callable, params, xs: tuple, mask: Array, chunk: int,
                     max_rows: int | None = None) -> Array:
    """``sum_t mask[e, t] * fn(params, *x[:, t]) / max(1, sum_t mask[e, t])``, ``[E]``.

    ``fn(params, *slices)`` maps time slices ``[E, c, ...]`` of each array in ``xs`` to
    ``[E, c]``; ``params`` is a pytree (e.g. network weights) shared by the episodes.
    Chunks are ``chunk`` steps long, or shorter so that one chunk of the whole batch (chains
    x episodes x steps) has at most ``max_rows`` rows: what keeps a wide layer's activations
    in cache whatever the batch (vmapped chains, 2N fused episodes).
    """

    @jax.custom_batching.custom_vmap
    def total(params, xs, mask):
        return _total(fn, chunk, max_rows, jax.tree.map(lambda x: x[None], params),
                      jax.tree.map(lambda x: x[None], xs), mask[None])[0]

    @total.def_vmap
    def rule(axis_size, in_batched, params, xs, mask):
        return _rule(fn, chunk, max_rows, axis_size, in_batched, params, xs, mask)

    sums = total(params, xs, mask)
    return sums / jnp.maximum(mask.sum(-1), 1)


def _broadcast(tree, batched, size):
    return jax.tree.map(
        lambda x, b: x if b else jnp.broadcast_to(x, (size, *x.shape)), tree, batched)


def _rule(fn, chunk, max_rows, axis_size, in_batched, params, xs, mask):
    p_b, xs_b, m_b = in_batched
    params, xs, mask = (_broadcast(t, b, axis_size) for t, b in
                        ((params, p_b), (xs, xs_b), (mask, m_b)))
    return _total(fn, chunk, max_rows, params, xs, mask), True


def _total(fn, chunk, max_rows, params, xs, mask):
    """Batched over a leading chain axis B: params [B, ...], xs [B, E, H, ...], mask [B, E, H]."""
    B, E, H = mask.shape
    c = max(1, min(chunk, H) if max_rows is None else min(chunk, H, max_rows // (B * E)))
    n_chunks = -(-H // c)
    pad = n_chunks * c - H
    if pad:
        xs = jax.tree.map(lambda x: jnp.pad(x, [(0, 0), (0, 0), (0, pad)] + [(0, 0)] * (x.ndim - 3)), xs)
        mask = jnp.pad(mask, [(0, 0), (0, 0), (0, pad)])
    per_chain = jax.vmap(fn)

    def body(acc, i):
        sl = lambda x: jax.lax.dynamic_slice_in_dim(x, i * c, c, axis=2)  # noqa: E731
        m = sl(mask)

        def run(_):
            vals = per_chain(params, *jax.tree.map(sl, xs))
            return jnp.sum(jnp.where(m, vals, 0.0), axis=-1)

        part = jax.lax.cond(jnp.any(m), run, lambda _: jnp.zeros(m.shape[:2]), None)
        return acc + part, None

    acc, _ = jax.lax.scan(body, jnp.zeros(mask.shape[:2]), jnp.arange(n_chunks))
    return acc
