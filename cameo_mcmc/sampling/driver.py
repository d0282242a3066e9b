"""The multi-chain driver: chains in ``vmap``, steps in one ``lax.scan``, a live progress bar,
segments with checkpoints, the chain axis sharded over devices.

``sample``'s options:

``evaluation_episodes = E > 0`` (model kernels only) also runs E fresh episodes of every
draw's policy inside the scan and keeps their mean return, ``model.solved`` flag and
mean length (``result.evaluations``), at the cost of E more episodes per step and chain.
``initial_state`` (e.g. a previous result's ``final_state``) continues those chains,
curiosity network included, instead of initialising new ones.

``checkpoint="DIR"`` with ``checkpoint_every=K``: the chains run in compiled segments of
K steps and after each the full kernel state (Phi's weights, optimiser state,
normalisers, stored episodes), the step index, the key and the draws so far are written
to ``DIR/checkpoint.npz`` atomically (``sampling.checkpoint``). A call whose DIR already
holds a checkpoint of the same run (same kernel, sizes and ``rng_key``) resumes from it:
the result is bitwise the uninterrupted run's (step k always uses the keys of step k).
A checkpoint of another run, or a truncated file, is a ``ValueError`` and is left as is.

``devices`` (default ``jax.devices()``: all of them) shards the chain axis over a 1-D
mesh with ``jax.shard_map``: each device runs its share of the chains as its own program
(its own early exit), chain c uses the same keys on any number of devices, so the draws
are the one-device draws. The chains go to the largest number of the devices that
divides ``num_chains``. Under ``jax.distributed.initialize`` (one process per host) every
process calls ``sample`` with the same arguments; the devices are all processes' and
every process gets the whole result.

Phases (``sampling.phases``): a kernel with an exploration phase (``cameo-novelty``)
explores for the model's fraction of a fresh run (its default schedule scaled to
``num_steps``; ``metadata["exploration_fitted"]`` says so), a schedule given is kept and
refused in one line if it leaves no retained draw; ``metadata["phases"]`` gives the draws
of each phase (``{"exploration": [0, E], "exact": [E, K]}``).

``draws_to`` (a draw sink, e.g. ``cameo_mcmc.diagnostics.DrawFolder(path, model)``): the
chains run in segments (``checkpoint_every`` steps, else the sink's ``segment_steps``) and
each segment's draws go to the sink as it ends, before the segment's checkpoint; the host
keeps none of them, so memory stays flat however long the run (the result's
``positions``, ``infos`` and ``evaluations`` are None and ``metadata["draws_to"]`` names the
sink; ``diagnostics.load_draws`` reads them back). Resumed from a checkpoint, the sink
drops what it holds beyond the checkpoint's step.
"""

from __future__ import annotations

import os
import time
import warnings
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from blackjax.base import SamplingAlgorithm

from ..envs.base import Array, is_concrete
from ..episodes.rollout import rollout
from ..kernels.base import chain_multiple, check_algorithm, is_population, min_chains, step_all
from ..kernels import specs
from ..kernels.hyperparameters import count
from ..keys import as_key, stream
from . import checkpoint as ckpt
from . import phases
from . import progress as bar_callback
from .progress import Progress
from .result import Evaluation, SampleResult, join_draws
from .sharding import CHAINS, chain_devices, chain_keys, gather, to_global

_COMPILED: dict = {}


def _compiled(run, key):
    if key not in _COMPILED:
        if len(_COMPILED) > 32:
            _COMPILED.clear()
        _COMPILED[key] = jax.jit(run)
    return _COMPILED[key]


def _check_arguments(algorithm, num_chains, num_steps, evaluation_episodes, checkpoint,
                     checkpoint_every, draws_to=None) -> tuple[int, int, int, int | None]:
    num_chains = count("num_chains", num_chains)
    num_steps = count("num_steps", num_steps)
    check_algorithm(algorithm)
    if isinstance(evaluation_episodes, bool) or not isinstance(evaluation_episodes, (int, np.integer)) \
            or evaluation_episodes < 0:
        raise ValueError(f"evaluation_episodes must be an integer >= 0, got {evaluation_episodes!r}")
    need, multiple = min_chains(algorithm), chain_multiple(algorithm)
    if is_population(algorithm) and (num_chains < need or num_chains % multiple):
        raise ValueError(f"num_chains must be even and >= {need} for a population kernel "
                         f"({getattr(algorithm, 'kernel_name', 'de')}: two halves of at least two chains), "
                         f"got {num_chains}")
    if evaluation_episodes and getattr(algorithm, "model", None) is None:
        raise ValueError("evaluation_episodes needs a model kernel (mcwm or cameo)")
    if (checkpoint is None) != (checkpoint_every is None):
        raise ValueError("checkpoint (a folder) and checkpoint_every (steps) go together")
    if checkpoint is not None:
        checkpoint_every = count("checkpoint_every", checkpoint_every)
        if os.path.exists(checkpoint) and not os.path.isdir(checkpoint):
            raise ValueError(f"checkpoint must be a folder, {checkpoint} is a file")
    if draws_to is not None:
        missing = [m for m in ("resume", "write", "segment_steps") if not hasattr(draws_to, m)]
        if missing:
            raise ValueError(f"draws_to must be a draw sink (e.g. cameo_mcmc.diagnostics.DrawFolder(path)) with "
                             f"resume, write and segment_steps; {type(draws_to).__name__} has no {', '.join(missing)}")
        count("draws_to.segment_steps", draws_to.segment_steps)
    return num_chains, num_steps, int(evaluation_episodes), checkpoint_every


def _initial_positions(model, initial_positions, initial_state, key, num_chains: int) -> Array:
    """The chains' starting points: given, a previous state's, or the model's policy draws."""
    if initial_state is not None:
        initial_positions = initial_state.position
    if initial_positions is None:
        if model is None:
            raise ValueError(
                "initial_positions is required for a generic kernel: pass an array "
                "[num_chains, *position_shape]"
            )
        initial_positions = jax.vmap(model.policy.init)(jax.random.split(key, num_chains))
    initial_positions = jnp.asarray(initial_positions)
    if initial_positions.ndim < 1 or initial_positions.shape[0] != num_chains:
        raise ValueError(
            f"initial_positions must have leading dimension num_chains={num_chains}, "
            f"got shape {initial_positions.shape}"
        )
    if is_concrete(initial_positions) and not np.all(np.isfinite(np.asarray(initial_positions))):  # on the host:
        # an eager jnp check costs a dispatch and a sync in every segment of a budget run
        bad = np.unique(np.nonzero(~np.isfinite(np.asarray(initial_positions)))[0]).tolist()
        raise ValueError(f"initial_positions has NaN or infinite values (chains {bad})")
    if model is not None:
        model.policy.check_theta(initial_positions)
        if initial_positions.ndim != 2:
            raise ValueError(
                f"initial_positions must be [num_chains, num_params={model.policy.num_params}], "
                f"got shape {initial_positions.shape}"
            )
    return initial_positions


def _initial_log_target(states):
    """Log-estimate + log-prior of each chain's starting state (pseudo-marginal kernels), or None."""
    if hasattr(states, "log_estimate") and hasattr(states, "log_prior"):
        return states.log_estimate + states.log_prior
    return None


def _check_start(start) -> None:
    if start is not None and not np.all(np.isfinite(np.asarray(start))):
        bad = np.nonzero(~np.isfinite(np.asarray(start)))[0].tolist()
        raise ValueError(f"chains {bad} started where the log-estimate or log-prior is not finite "
                         f"(NaN or -inf): they could never move; give initial_positions inside the "
                         f"prior's support where the estimator is finite")


def initial_states(algorithm: SamplingAlgorithm, rng_key: Array, *, num_chains: int,
                   initial_positions: Array | None = None) -> Any:
    """The chains' initial states exactly as ``sample(algorithm, rng_key, ...)`` makes them (the
    same keys and positions), computed by a small program of their own. ``sample`` with
    ``initial_state=`` these then compiles only the continuing program, which later segments
    (``sample_budget``) reuse, instead of a fresh program and a continuing one."""
    model = getattr(algorithm, "model", None)
    k_pos, k_init, _ = jax.random.split(as_key(rng_key), 3)
    positions = _initial_positions(model, initial_positions, None, k_pos, num_chains)
    states = jax.jit(jax.vmap(algorithm.init))(positions, chain_keys(k_init, num_chains, False))
    _check_start(_initial_log_target(states))
    return states


def _warn_resets(infos) -> None:
    """One host-side warning when CAMEO's curiosity network blew up and was reset."""
    reset = None if infos is None else getattr(getattr(infos, "cold", infos), "curiosity_reset", None)
    if reset is not None:
        n = int(np.asarray(reset).sum())
        if n:
            warnings.warn(f"the curiosity network blew up (L non-finite or beyond max_error) and was "
                          f"reset {n} times; those steps were scored without curiosity "
                          f"(infos.curiosity_reset; try a smaller learning_rate)", RuntimeWarning, stacklevel=3)


def _program(algorithm, *, num_chains: int, num_steps: int, evaluation_episodes: int, every: int,
             progress: bool, length: int, fresh: bool, devs: list, mesh, impl):
    """The compiled scan over steps [start, start + length). Nothing per-call is closed over
    (the bar is reached through ``progress.update``): later calls with the same algorithm and
    sizes reuse it."""
    sharded = mesh is not None
    model = getattr(algorithm, "model", None)

    def evaluate(theta, key):
        traj = rollout(model.env, model.policy, theta, key, evaluation_episodes)
        ret = traj.returns(1.0)
        return Evaluation(jnp.mean(ret), model.solved(ret), jnp.mean(traj.lengths.astype(jnp.float32)))

    def run(initial_positions, k_init, k_steps, states, k_eval, start):
        # keys travel as raw key data (what a global array can hold), typed again here
        k_init, k_steps, k_eval = (jax.random.wrap_key_data(k, impl=impl) for k in (k_init, k_steps, k_eval))
        if fresh:
            states = jax.vmap(algorithm.init)(initial_positions, chain_keys(k_init, num_chains, sharded))

        def one_step(states, k):
            keys = chain_keys(jax.random.fold_in(k_steps, k), num_chains, sharded)
            states, infos = step_all(algorithm, keys, states, CHAINS if sharded else None)
            evals = None
            if evaluation_episodes:
                eval_keys = chain_keys(jax.random.fold_in(k_eval, k), num_chains, sharded)
                evals = jax.vmap(evaluate)(states.position, eval_keys)
            if progress:
                jax.lax.cond((k % every == 0) | (k == num_steps - 1),
                             lambda: jax.debug.callback(bar_callback.update, k), lambda: None)
            return states, (states.position, infos, evals)

        start_target = _initial_log_target(states)
        final, (positions, infos, evals) = jax.lax.scan(one_step, states, start + jnp.arange(length))
        swap = lambda x: jnp.swapaxes(x, 0, 1)  # noqa: E731  [draw, chain] -> [chain, draw]
        return (jax.tree.map(swap, positions), jax.tree.map(swap, infos),
                jax.tree.map(swap, evals), final, start_target)

    key = (algorithm.init, algorithm.step, num_chains, num_steps, evaluation_episodes,
           bool(progress), length, fresh, tuple(devs) if sharded else None, str(impl))
    if not sharded:
        return _compiled(run, key)
    chain, rep = jax.sharding.PartitionSpec(CHAINS), jax.sharding.PartitionSpec()
    states_spec = None if fresh else chain
    local = jax.shard_map(run, mesh=mesh, in_specs=(chain, rep, rep, states_spec, rep, rep),
                          out_specs=chain, check_vma=False)
    return _compiled(local, key)


def _concatenate(parts):
    """One segment's draws, or the segments' joined along the draw axis (none when they went
    to a sink)."""
    if not parts:
        return None, None, None
    if len(parts) == 1:
        return parts[0]
    positions = join_draws(*[p[0] for p in parts])
    infos = join_draws(*[p[1] for p in parts])
    evals = None if parts[0][2] is None else join_draws(*[p[2] for p in parts])
    return positions, infos, evals


def _run_segments(algorithm, program: dict, keys, initial_positions, initial_state, bar: Progress,
                  identity: dict, *, num_steps: int, checkpoint, checkpoint_every, draws_to=None,
                  metadata=None):
    """One segment, or segments of ``checkpoint_every`` steps with a checkpoint after each
    (resumed from ``checkpoint`` when it holds this run's), or of ``draws_to.segment_steps``
    steps each written to the sink: (final states, the segments' draws kept in memory, the
    initial positions)."""
    k_init, k_steps, k_eval = keys
    num_chains, mesh = program["num_chains"], program["mesh"]
    sharded = mesh is not None
    seg_len = num_steps if checkpoint is None else checkpoint_every
    if checkpoint is None and draws_to is not None:
        seg_len = int(draws_to.segment_steps)
    done, parts, states = 0, [], initial_state
    if checkpoint is not None:
        states, done, parts, initial_positions = ckpt.resume_run(
            checkpoint, algorithm, identity, k_steps, num_chains, initial_positions, k_init, states)
    if draws_to is not None:  # the sink drops what it holds beyond the checkpoint (written before it)
        draws_to.resume(done, identity)
    bar_callback.ACTIVE[0] = bar
    try:
        bar.skip_to(done)
        while done < num_steps:
            length = min(seg_len, num_steps - done)
            fresh = states is None
            args = (initial_positions, *(jax.random.key_data(k) for k in (k_init, k_steps)), states,
                    jax.random.key_data(k_eval), jnp.int32(done))
            if sharded and jax.process_count() > 1:  # global arrays from every process's copy
                args = tuple(jax.tree.map(lambda x, c=c: to_global(x, mesh, c), a)
                             for a, c in zip(args, (True, False, False, True, False, False)))
            out = _program(algorithm, length=length, fresh=fresh, **program)(*args)
            positions, infos, evals, final, start = gather(out)
            jax.block_until_ready(positions)
            if fresh:
                _check_start(start)
            if draws_to is None:
                parts.append((positions, infos, evals))
            else:  # on disk before the checkpoint that counts it; not kept here
                _warn_resets(infos)
                draws_to.write(done, positions, infos, evals, metadata)
            states, done = final, done + length
            if checkpoint is not None:
                ckpt.write_run(checkpoint, identity, done, states, parts, initial_positions)
    finally:
        bar_callback.ACTIVE[0] = None
        bar.close()
    return states, parts, initial_positions


def _mesh(algorithm, devices, num_chains: int, checkpoint):
    """The devices the chains go to and their 1-D mesh (None on one device)."""
    devs = chain_devices(devices, num_chains, chain_multiple(algorithm))
    sharded = len(devs) > 1
    if sharded and checkpoint is not None and jax.process_count() > 1:
        raise ValueError("checkpoints are written by one process: with several processes "
                         "(jax.distributed) run without checkpoint=, or on one process")
    return devs, (jax.sharding.Mesh(np.asarray(devs), (CHAINS,)) if sharded else None)


def _metadata(algorithm, model, num_chains: int, num_steps: int, evaluation_episodes: int, fitted: dict) -> dict:
    """The run's record: kernel, hyperparameters (the resolved engine among them), sizes, phases."""
    return {
        "kernel": getattr(algorithm, "kernel_name", "custom"),
        "hyperparameters": dict(getattr(algorithm, "hyperparameters", {})),
        "model": getattr(model, "name", None),
        "num_chains": num_chains,
        "num_steps": num_steps,
        "evaluation_episodes": evaluation_episodes,
        "phases": phases.phases_of(algorithm, num_steps),
        **fitted,
    }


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
    draws_to: Any = None,
    engine: str | None = None,
) -> SampleResult:
    """Run ``num_chains`` chains of ``num_steps`` steps each, one compiled program.

    ``initial_positions`` (``[chain, *shape]``) defaults to draws from the model's policy
    (``policy.init``, theta_0 ~ N(0, sigma_p^2 I)) for ``mcwm``/``cameo``; it is required for
    a generic ``pseudo_marginal`` kernel. Keys: ``rng_key`` splits into (positions, init,
    steps); step k uses ``split(fold_in(steps, k), num_chains)``. The options (evaluation,
    continued chains, checkpoints, devices, phases, draws on disk): the module docstring.

    Parameters
    ----------
    algorithm : SamplingAlgorithm, PopulationAlgorithm or ModelAlgorithm
        The kernel (``cm.mcwm(model)``, ``model.algorithm(NAME)``, a BlackJAX pair of one's own).
    rng_key : jax.Array
        A typed or raw key; it splits into (positions, init, steps).
    num_chains, num_steps : int
        Chains and MH steps (a population kernel: an even number of at least 4 chains for ``de``).
    initial_positions : array, optional
        ``[chain, *shape]``; default: the model's policy draws.
    progress : bool
        A live progress bar.
    evaluation_episodes, initial_state, checkpoint, checkpoint_every, devices, draws_to, engine
        Fresh episodes of every draw (``result.evaluations``); chains to continue (a previous
        ``final_state``); a folder of atomic checkpoints and the steps between them (a second
        call resumes); the chain axis's devices (default: all); a sink for each segment's draws;
        the episode engine to rebuild the kernel on (``kernels.specs.with_engine``).

    Returns
    -------
    SampleResult
        ``positions [chain, draw, ...]`` (after every step), ``infos`` (``KernelInfo`` fields
        first), ``final_state``, ``initial_positions``, ``evaluations`` and ``metadata``.
    """
    t_start = time.perf_counter()
    algorithm = specs.with_engine(algorithm, engine)
    num_chains, num_steps, evaluation_episodes, checkpoint_every = _check_arguments(
        algorithm, num_chains, num_steps, evaluation_episodes, checkpoint, checkpoint_every, draws_to)
    fitted = {}
    if initial_state is None:  # a fresh run: the kernel's exploration fitted to it (continued chains keep their clock)
        algorithm, fitted = phases.fit_exploration(algorithm, num_steps)
    model = getattr(algorithm, "model", None)
    rng_key = as_key(rng_key)
    k_pos, k_init, k_steps = jax.random.split(rng_key, 3)
    k_eval = stream(rng_key, "evaluation")
    initial_positions = _initial_positions(model, initial_positions, initial_state, k_pos, num_chains)

    devs, mesh = _mesh(algorithm, devices, num_chains, checkpoint)
    bar = Progress(num_steps, getattr(algorithm, "kernel_name", "sampling"), progress)
    program = dict(num_chains=num_chains, num_steps=num_steps, evaluation_episodes=evaluation_episodes,
                   every=bar.every, progress=progress, devs=devs, mesh=mesh, impl=jax.random.key_impl(rng_key))

    keys = (k_init, k_steps, k_eval)
    identity = ckpt.run_identity(algorithm, rng_key, num_chains, num_steps, evaluation_episodes)
    identity.update({"draws_to_sink": True} if draws_to is not None else {})  # a run keeping draws resumes no sink's
    metadata = _metadata(algorithm, model, num_chains, num_steps, evaluation_episodes, fitted)
    states, parts, initial_positions = _run_segments(
        algorithm, program, keys, initial_positions, initial_state, bar, identity,
        num_steps=num_steps, checkpoint=checkpoint, checkpoint_every=checkpoint_every, draws_to=draws_to,
        metadata=metadata)
    positions, infos, evals = _concatenate(parts)
    _warn_resets(infos)
    metadata["wall_time_s"] = time.perf_counter() - t_start
    if draws_to is not None:
        metadata["draws_to"] = str(getattr(draws_to, "path", type(draws_to).__name__))
    return SampleResult(positions, infos, states, initial_positions, evals, metadata)
