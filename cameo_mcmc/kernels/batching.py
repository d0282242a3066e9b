"""A ``lax.cond`` that stays a skip under ``vmap``.

Under ``vmap`` a ``cond`` with a batched predicate becomes a ``select``: both branches run for
every element, so work meant to be skipped (training a frozen curiosity network) is paid
anyway. ``when_any`` moves the batch inside instead (``custom_vmap``, as ``rollout`` and
``chunked`` do for their early exits): the predicate is reduced with ``any`` over the batch,
the work runs once for the whole batch when some element needs it, and the elements whose
predicate is false take ``false_fn``'s value. Nested vmaps (chains x tempering levels)
flatten into one ``any``.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

from ..envs.base import Array

__all__ = ["when_any"]


def when_any(pred: Array, true_fn: Callable, false_fn: Callable, *operands):
    """``lax.cond(pred, true_fn, false_fn, *operands)``, vmapped as described above.

    Parameters
    ----------
    pred : Array
        bool; batched under ``vmap``.
    true_fn, false_fn : callable
        Pure functions of ``operands`` alone (no batched values closed over): pass everything
        that varies along a batch as an operand.
    *operands
        Their arguments.

    Returns
    -------
    pytree
        ``true_fn(*operands)`` where ``pred``, else ``false_fn(*operands)``; ``true_fn`` runs
        once for a whole batch when any element needs it, never when none does.
    """
    return _skip(true_fn, false_fn)(jnp.asarray(pred, bool), *operands)


def _skip(true_fn: Callable, false_fn: Callable):
    @jax.custom_batching.custom_vmap
    def f(pred, *operands):
        return jax.lax.cond(pred, true_fn, false_fn, *operands)

    @f.def_vmap
    def rule(axis_size, in_batched, pred, *operands):
        operands = [
            jax.tree.map(lambda x: x if b else jnp.broadcast_to(x, (axis_size, *jnp.shape(x))), o)
            for o, b in zip(operands, in_batched[1:])
        ]
        pred = pred if in_batched[0] else jnp.broadcast_to(pred, (axis_size,))
        v_true, v_false = jax.vmap(true_fn), jax.vmap(false_fn)

        def batch_true(p, *ops):
            a, b = v_true(*ops), v_false(*ops)
            return jax.tree.map(lambda x, y: jnp.where(p.reshape(p.shape + (1,) * (x.ndim - 1)), x, y), a, b)

        out = _skip(batch_true, lambda p, *ops: v_false(*ops))(jnp.any(pred), pred, *operands)
        return out, jax.tree.map(lambda _: True, out)

    return f
