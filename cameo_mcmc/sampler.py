"""Multi-chain driver: chains in ``vmap``, steps in one ``lax.scan``, a live progress bar."""

from __future__ import annotations

import json
import os
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from blackjax.base import SamplingAlgorithm

from .envs.base import Array
from .envs.base import is_concrete
from .keys import as_key, stream


class ModelSamplingAlgorithm(SamplingAlgorithm):
    """A ``SamplingAlgorithm`` that also knows the model it samples (``mcwm``, ``cameo``, ``pt-*``).

    It is still the ``(init, step)`` NamedTuple BlackJAX users expect (unpacking, indexing,
    ``blackjax`` utilities); ``model``, ``kernel_name``, ``hyperparameters`` and, for parallel
    tempering, ``replica`` are declared constructor arguments that ``_replace`` carries over
    (a plain NamedTuple subclass with attributes set afterwards lost them there). They let
    ``sample`` draw initial positions from the model's policy and the diagnostics record
    the kernel and its hyperparameters.
    """

    model: Any
    kernel_name: str
    hyperparameters: dict
    replica: Any

    _META = ("model", "kernel_name", "hyperparameters", "replica")

    def __new__(cls, init, step, model=None, kernel_name: str = "custom",
                hyperparameters: dict | None = None, replica: Any = None):
        self = super().__new__(cls, init, step)
        self.model, self.kernel_name = model, kernel_name
        self.hyperparameters, self.replica = dict(hyperparameters or {}), replica
        return self

    def _replace(self, **changes):
        meta = {k: changes.pop(k, getattr(self, k)) for k in self._META}
        base = SamplingAlgorithm(self.init, self.step)._replace(**changes)
        return ModelSamplingAlgorithm(base.init, base.step, **meta)


def with_model(algorithm: SamplingAlgorithm, model, kernel_name: str, hyperparameters: dict,
               replica: Any = None) -> ModelSamplingAlgorithm:
    return ModelSamplingAlgorithm(algorithm.init, algorithm.step, model, kernel_name, hyperparameters, replica)


class Evaluation(NamedTuple):
    """Fresh evaluation episodes of each draw's policy, computed inside the scan."""

    mean_return: Array  # [chain, draw], undiscounted
    solved: Array  # [chain, draw] bool, model.solved on those episodes
    mean_length: Array  # [chain, draw]


class SampleResult(NamedTuple):
    positions: Array  # [chain, draw, *position_shape]
    infos: Any  # each leaf [chain, draw, ...]
    final_state: Any  # the chains' last states (leading [chain]); resume from here
    initial_positions: Array  # [chain, *position_shape]
    evaluations: Evaluation | None = None  # with evaluation_episodes > 0
    metadata: dict | None = None  # kernel, hyperparameters, sizes, wall time


def _check_count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


class _Progress:
    """A tqdm bar advanced from inside the compiled scan through ``jax.debug.callback``."""

    def __init__(self, total: int, desc: str, enabled: bool):
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="step", dynamic_ncols=True)
        self.every = max(1, total // 100)

    def update(self, i):
        if self.bar is not None:
            done = int(i) + 1
            self.bar.update(done - self.bar.n)

    def close(self):
        if self.bar is not None:
            self.bar.close()


_COMPILED: dict = {}
_ACTIVE_BAR: list = [None]  # the bar of the sample() call now running (one at a time per process)


def _progress_update(i) -> None:
    """The compiled program's progress callback: a module-level function, so the program
    does not close over a per-call bar and is reused by every call (bar or no bar)."""
    bar = _ACTIVE_BAR[0]
    if bar is not None:
        bar.update(i)


def _run_meta(algorithm, rng_key, num_chains, num_steps, evaluation_episodes) -> dict:
    return {"kernel": getattr(algorithm, "kernel_name", "custom"),
            "hyperparameters": json.dumps(getattr(algorithm, "hyperparameters", {}), sort_keys=True, default=repr),
            "num_chains": num_chains, "num_steps": num_steps, "evaluation_episodes": evaluation_episodes,
            "rng_key": np.asarray(jax.random.key_data(rng_key)).ravel().tolist()}


def _write_checkpoint(folder, algorithm, rng_key, num_chains, num_steps, evaluation_episodes, done,
                      states, parts, initial_positions) -> None:
    from . import checkpoint as ckpt

    cat = lambda *xs: np.concatenate([np.asarray(x) for x in xs], axis=1)  # noqa: E731
    draws = {"positions": cat(*[p[0] for p in parts]),
             "infos": jax.tree.map(cat, *[p[1] for p in parts])}
    if parts[0][2] is not None:
        draws["evaluations"] = jax.tree.map(cat, *[p[2] for p in parts])
    meta = {**_run_meta(algorithm, rng_key, num_chains, num_steps, evaluation_episodes), "step": done}
    ckpt.save(folder, meta, {"state": states, "initial_positions": initial_positions, **draws})


def _resume(folder, algorithm, rng_key, num_chains, num_steps, evaluation_episodes, initial_positions,
            k_init, initial_state):
    """(state, steps done, draws so far, initial positions) from ``folder``'s checkpoint, or
    a fresh start when there is none."""
    from . import checkpoint as ckpt

    if not ckpt.exists(folder):
        return initial_state, 0, [], initial_positions
    meta, saved = ckpt.load(folder)
    want = _run_meta(algorithm, rng_key, num_chains, num_steps, evaluation_episodes)
    diff = [k for k in want if meta.get(k) != want[k]]
    if diff:
        raise ValueError(f"{ckpt.path_of(folder)} is a checkpoint of another run (its {', '.join(diff)} "
                         f"differ); it was left untouched: use another folder or the same arguments")
    init_shape = jax.eval_shape(jax.vmap(algorithm.init), initial_positions,
                                jax.random.split(k_init, num_chains))
    state = ckpt.restore(init_shape if initial_state is None else initial_state, saved["state"], "state")
    positions0 = ckpt.restore(initial_positions, saved["initial_positions"], "initial positions")
    done = int(meta["step"])
    # The draws so far, shaped like one segment's output (the info's structure from the kernel).
    info_shape = jax.eval_shape(lambda k, s: jax.vmap(algorithm.step)(jax.random.split(k, num_chains), s)[1],
                                rng_key, init_shape)
    info_template = jax.tree.map(lambda x: jax.ShapeDtypeStruct((num_chains, done) + x.shape[1:], x.dtype),
                                 info_shape)
    infos = ckpt.restore(info_template, saved["infos"], "draws")
    positions = jnp.asarray(saved["positions"][0])
    evals = None
    if "evaluations" in saved:
        evals = Evaluation(*[jnp.asarray(x) for x in saved["evaluations"]])
    return state, done, [(positions, infos, evals)], positions0


def _initial_log_target(states):
    """Log-estimate + log-prior of each chain's starting state (pseudo-marginal kernels), or None."""
    if hasattr(states, "log_estimate") and hasattr(states, "log_prior"):
        return states.log_estimate + states.log_prior
    return None


def _warn_resets(infos) -> None:
    """One host-side warning when CAMEO's curiosity network blew up and was reset."""
    reset = getattr(getattr(infos, "cold", infos), "curiosity_reset", None)
    if reset is not None:
        n = int(np.asarray(reset).sum())
        if n:
            import warnings

            warnings.warn(f"the curiosity network blew up (L non-finite or beyond max_error) and was "
                          f"reset {n} times; those steps were scored without curiosity "
                          f"(infos.curiosity_reset; try a smaller learning_rate)", RuntimeWarning, stacklevel=3)


def _compiled(run, key):
    if key is None:
        return jax.jit(run)
    if key not in _COMPILED:
        if len(_COMPILED) > 32:
            _COMPILED.clear()
        _COMPILED[key] = jax.jit(run)
    return _COMPILED[key]


CHAINS = "chains"  # the mesh axis the chains are sharded over


def chain_devices(devices: Any, num_chains: int) -> list:
    """The devices the chains run on: ``devices`` (None: ``jax.devices()``, every device of the
    run, all processes' under ``jax.distributed``), cut to the largest count that divides
    ``num_chains`` (each device runs the same number of chains)."""
    devs = list(jax.devices() if devices is None else devices)
    if not devs:
        raise ValueError("devices must name at least one device")
    n = max(d for d in range(1, len(devs) + 1) if num_chains % d == 0)
    return devs[:n]


def _chain_keys(key, num_chains: int, sharded: bool):
    """``split(key, num_chains)``, or this device's slice of it inside the sharded program:
    chain c gets the same key on any number of devices."""
    keys = jax.random.split(key, num_chains)
    if not sharded:
        return keys
    local = num_chains // jax.lax.axis_size(CHAINS)
    return jax.lax.dynamic_slice_in_dim(keys, jax.lax.axis_index(CHAINS) * local, local)


def _to_global(x, mesh, chain_axis: bool):
    """A host value as a global array: the chain axis split over the mesh, or replicated
    (every process computed the same value from the same key)."""
    if isinstance(x, jax.Array) and not x.is_fully_addressable:
        return x
    x = np.asarray(x)
    spec = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(CHAINS) if chain_axis
                                      else jax.sharding.PartitionSpec())
    return jax.make_array_from_callback(x.shape, spec, lambda idx: x[idx])


def _gather(tree):
    """Every process gets the whole of each output (multi-process runs)."""
    if jax.process_count() == 1:
        return tree
    from jax.experimental import multihost_utils

    return jax.tree.map(lambda x: multihost_utils.process_allgather(x, tiled=True), tree)


def sample(
    algorithm: SamplingAlgorithm,
    rng_key: Array,
    *,
    num_chains: int,
    num_steps: int,
    initial_positions: Array | None = None,
    progress: bool = True,
    evaluation_episodes: int = 0,
    initial_state: Any = None,
    checkpoint: str | None = None,
    checkpoint_every: int | None = None,
    devices: Any = None,
) -> SampleResult:
    """Run ``num_chains`` chains of ``num_steps`` steps each, one compiled program.

    ``initial_positions`` (``[chain, *shape]``) defaults to draws from the model's policy
    (``policy.init``, theta_0 ~ N(0, sigma_p^2 I)) for ``mcwm``/``cameo``; it is required for
    a generic ``pseudo_marginal`` kernel. Keys: ``rng_key`` splits into (positions, init,
    steps); step k uses ``split(fold_in(steps, k), num_chains)``. The output holds the
    positions after every step and the kernel's info, nothing per step bigger than that.

    ``evaluation_episodes = E > 0`` (model kernels only) also runs E fresh episodes of every
    draw's policy inside the scan and keeps their mean return, ``model.solved`` flag and
    mean length (``result.evaluations``), at the cost of E more episodes per step and chain.
    ``initial_state`` (e.g. a previous result's ``final_state``) continues those chains,
    curiosity network included, instead of initialising new ones.

    ``checkpoint="DIR"`` with ``checkpoint_every=K``: the chains run in compiled segments of
    K steps and after each the full kernel state (Phi's weights, optimiser state,
    normalisers, stored episodes), the step index, the key and the draws so far are written
    to ``DIR/checkpoint.npz`` atomically (``cameo_mcmc.checkpoint``). A call whose DIR already
    holds a checkpoint of the same run (same kernel, sizes and ``rng_key``) resumes from it:
    the result is bitwise the uninterrupted run's (step k always uses the keys of step k).
    A checkpoint of another run, or a truncated file, is a ``ValueError`` and is left as is.

    ``devices`` (default ``jax.devices()``: all of them) shards the chain axis over a 1-D
    mesh with ``jax.shard_map``: each device runs its share of the chains as its own program
    (its own early exit), chain c uses the same keys on any number of devices, so the draws
    are the one-device draws (tested on 2 host devices). The chains go to the largest number
    of the devices that divides ``num_chains``. Under ``jax.distributed.initialize`` (one
    process per host) every process calls ``sample`` with the same arguments; the devices
    are all processes' and every process gets the whole result.
    """
    import time

    t_start = time.perf_counter()
    num_chains = _check_count("num_chains", num_chains)
    num_steps = _check_count("num_steps", num_steps)
    if not isinstance(algorithm, SamplingAlgorithm):
        raise ValueError(f"algorithm must be a blackjax SamplingAlgorithm, got {type(algorithm)}")
    model = getattr(algorithm, "model", None)
    if isinstance(evaluation_episodes, bool) or not isinstance(evaluation_episodes, (int, np.integer)) \
            or evaluation_episodes < 0:
        raise ValueError(f"evaluation_episodes must be an integer >= 0, got {evaluation_episodes!r}")
    if evaluation_episodes and model is None:
        raise ValueError("evaluation_episodes needs a model kernel (mcwm or cameo)")
    rng_key = as_key(rng_key)
    if (checkpoint is None) != (checkpoint_every is None):
        raise ValueError("checkpoint (a folder) and checkpoint_every (steps) go together")
    if checkpoint is not None:
        checkpoint_every = _check_count("checkpoint_every", checkpoint_every)
        if os.path.exists(checkpoint) and not os.path.isdir(checkpoint):
            raise ValueError(f"checkpoint must be a folder, {checkpoint} is a file")
    k_pos, k_init, k_steps = jax.random.split(rng_key, 3)
    k_eval = stream(rng_key, "evaluation")
    if initial_state is not None:
        initial_positions = initial_state.position
    if initial_positions is None:
        if model is None:
            raise ValueError(
                "initial_positions is required for a generic kernel: pass an array "
                "[num_chains, *position_shape]"
            )
        initial_positions = jax.vmap(model.policy.init)(jax.random.split(k_pos, num_chains))
    initial_positions = jnp.asarray(initial_positions)
    if initial_positions.ndim < 1 or initial_positions.shape[0] != num_chains:
        raise ValueError(
            f"initial_positions must have leading dimension num_chains={num_chains}, "
            f"got shape {initial_positions.shape}"
        )
    if is_concrete(initial_positions) and not bool(jnp.all(jnp.isfinite(initial_positions))):
        bad = np.unique(np.nonzero(~np.isfinite(np.asarray(initial_positions)))[0]).tolist()
        raise ValueError(f"initial_positions has NaN or infinite values (chains {bad})")
    if model is not None:
        model.policy.check_theta(initial_positions)
        if initial_positions.ndim != 2:
            raise ValueError(
                f"initial_positions must be [num_chains, num_params={model.policy.num_params}], "
                f"got shape {initial_positions.shape}"
            )

    devs = chain_devices(devices, num_chains)
    sharded = len(devs) > 1
    if sharded and checkpoint is not None and jax.process_count() > 1:
        raise ValueError("checkpoints are written by one process: with several processes "
                         "(jax.distributed) run without checkpoint=, or on one process")
    mesh = jax.sharding.Mesh(np.asarray(devs), (CHAINS,)) if sharded else None
    impl = jax.random.key_impl(rng_key)
    bar = _Progress(num_steps, getattr(algorithm, "kernel_name", "sampling"), progress)
    every = bar.every

    def program(length: int, fresh: bool):
        """The compiled scan over steps [start, start + length). Nothing per-call is closed
        over (the bar is reached through _progress_update): later calls with the same
        algorithm and sizes reuse it."""

        def run(initial_positions, k_init, k_steps, states, k_eval, start):
            # keys travel as raw key data (what a global array can hold), typed again here
            k_init, k_steps, k_eval = (jax.random.wrap_key_data(k, impl=impl) for k in (k_init, k_steps, k_eval))
            if fresh:
                states = jax.vmap(algorithm.init)(initial_positions, _chain_keys(k_init, num_chains, sharded))

            def one_step(states, k):
                keys = _chain_keys(jax.random.fold_in(k_steps, k), num_chains, sharded)
                states, infos = jax.vmap(algorithm.step)(keys, states)
                evals = None
                if evaluation_episodes:
                    from .rollout import rollout

                    def evaluate(theta, key):
                        traj = rollout(model.env, model.policy, theta, key, int(evaluation_episodes))
                        ret = traj.returns(1.0)
                        return Evaluation(jnp.mean(ret), model.solved(ret),
                                          jnp.mean(traj.lengths.astype(jnp.float32)))

                    eval_keys = _chain_keys(jax.random.fold_in(k_eval, k), num_chains, sharded)
                    evals = jax.vmap(evaluate)(states.position, eval_keys)
                if progress:
                    jax.lax.cond(
                        (k % every == 0) | (k == num_steps - 1),
                        lambda: jax.debug.callback(_progress_update, k),
                        lambda: None,
                    )
                return states, (states.position, infos, evals)

            start_target = _initial_log_target(states)
            final, (positions, infos, evals) = jax.lax.scan(
                one_step, states, start + jnp.arange(length))
            swap = lambda x: jnp.swapaxes(x, 0, 1)  # noqa: E731  [draw, chain] -> [chain, draw]
            return (jax.tree.map(swap, positions), jax.tree.map(swap, infos),
                    jax.tree.map(swap, evals), final, start_target)

        key = (algorithm.init, algorithm.step, num_chains, num_steps, int(evaluation_episodes),
               bool(progress), length, fresh, tuple(devs) if sharded else None, str(impl))
        if not sharded:
            return _compiled(run, key)
        chain, rep = jax.sharding.PartitionSpec(CHAINS), jax.sharding.PartitionSpec()
        states_spec = None if fresh else chain
        local = jax.shard_map(run, mesh=mesh, in_specs=(chain, rep, rep, states_spec, rep, rep),
                              out_specs=chain, check_vma=False)
        return _compiled(local, key)

    # The run: one segment, or segments of checkpoint_every steps with a checkpoint after each.
    seg_len = num_steps if checkpoint is None else checkpoint_every
    done, parts, states = 0, [], initial_state
    if checkpoint is not None:
        states, done, parts, initial_positions = _resume(
            checkpoint, algorithm, rng_key, num_chains, num_steps, int(evaluation_episodes),
            initial_positions, k_init, states)
    _ACTIVE_BAR[0] = bar
    try:
        if progress and done and bar.bar is not None:
            bar.bar.update(done)
        while done < num_steps:
            length = min(seg_len, num_steps - done)
            fresh = states is None
            args = (initial_positions, *(jax.random.key_data(k) for k in (k_init, k_steps)), states,
                    jax.random.key_data(k_eval), jnp.int32(done))
            if sharded and jax.process_count() > 1:  # global arrays from every process's copy
                args = tuple(jax.tree.map(lambda x, c=c: _to_global(x, mesh, c), a)
                             for a, c in zip(args, (True, False, False, True, False, False)))
            positions, infos, evals, final, start = _gather(program(length, fresh)(*args))
            jax.block_until_ready(positions)
            if fresh and start is not None and not np.all(np.isfinite(np.asarray(start))):
                bad = np.nonzero(~np.isfinite(np.asarray(start)))[0].tolist()
                raise ValueError(f"chains {bad} started where the log-estimate or log-prior is not finite "
                                 f"(NaN or -inf): they could never move; give initial_positions inside the "
                                 f"prior's support where the estimator is finite")
            parts.append((positions, infos, evals))
            states, done = final, done + length
            if checkpoint is not None:
                _write_checkpoint(checkpoint, algorithm, rng_key, num_chains, num_steps,
                                  int(evaluation_episodes), done, states, parts, initial_positions)
    finally:
        _ACTIVE_BAR[0] = None
        bar.close()
    final = states
    cat = lambda *xs: jnp.concatenate(xs, axis=1)  # noqa: E731
    if len(parts) == 1:
        positions, infos, evals = parts[0]
    else:
        positions = cat(*[p[0] for p in parts])
        infos = jax.tree.map(cat, *[p[1] for p in parts])
        evals = None if parts[0][2] is None else jax.tree.map(cat, *[p[2] for p in parts])
    _warn_resets(infos)
    metadata = {
        "kernel": getattr(algorithm, "kernel_name", "custom"),
        "hyperparameters": dict(getattr(algorithm, "hyperparameters", {})),
        "model": getattr(model, "name", None),
        "num_chains": num_chains,
        "num_steps": num_steps,
        "evaluation_episodes": int(evaluation_episodes),
        "wall_time_s": time.perf_counter() - t_start,
    }
    return SampleResult(positions, infos, final, initial_positions, evals, metadata)


def sample_budget(
    algorithm: SamplingAlgorithm,
    rng_key: Array,
    *,
    num_chains: int,
    budget: int,
    segment: int = 25,
    max_steps: int | None = None,
    progress: bool = False,
) -> SampleResult:
    """Run ``num_chains`` chains until they have simulated ``budget`` env steps in all.

    Kernels differ in env steps per MH step (MCwM 2N episodes, exact PM N, the bootstrap
    N, and episode lengths change along the chain), so comparisons are made at one env-step
    budget. The chains run in compiled segments of ``segment`` steps (one ``sample`` call
    each, the compiled program reused), continued from the previous segment's state; the
    budget is checked between segments, so it is overshot by less than one segment.
    ``max_steps`` caps the MH steps (a kernel stuck on one-step episodes would otherwise
    take a hundred thousand steps): then the budget may be left unspent, and
    ``metadata["env_steps"]`` says how much was spent. Segment i uses ``fold_in(rng_key, i)``."""
    from .diagnostics.inference_data import env_steps

    rng_key = as_key(rng_key)
    _check_count("budget", budget)
    segment = _check_count("segment", segment)
    cap = None if max_steps is None else _check_count("max_steps", max_steps)
    results, spent, state, i = [], 0, None, 0
    while spent < budget and (cap is None or i * segment < cap):
        r = sample(algorithm, jax.random.fold_in(rng_key, i), num_chains=num_chains,
                   num_steps=segment, progress=False, initial_state=state)
        results.append(r)
        state = r.final_state
        spent += int(env_steps(r.infos).sum())
        i += 1
        if progress:
            import sys

            print(f"  {getattr(algorithm, 'kernel_name', 'sampling')}: {spent:,}/{budget:,} env steps",
                  file=sys.stderr)
    cat = lambda *xs: jnp.concatenate(xs, axis=1)  # noqa: E731
    return results[0]._replace(
        positions=cat(*[r.positions for r in results]),
        infos=jax.tree.map(cat, *[r.infos for r in results]),
        final_state=state,
        metadata={**results[0].metadata, "num_steps": segment * len(results),
                  "env_step_budget": int(budget), "env_steps": spent,
                  "wall_time_s": float(np.sum([r.metadata["wall_time_s"] for r in results]))},
    )
