"""Run by tests/sampling/test_sharding.py in fresh processes (device count and jax.distributed are
set before JAX starts): samples chains and writes their draws to an .npz file.

    python tests/sharding_worker.py OUT.npz MODEL KERNEL CHAINS STEPS DEVICES [PROCESS_ID NUM_PROCESSES PORT]

DEVICES: "all" (the default, every device of the run) or "one" (the first device only).
KERNEL: a model kernel, or cameo:KIND (CAMEO with the shared novelty estimator KIND).
"""

import os
import sys

out, model_name, kernel, chains, steps, devices = sys.argv[1:7]
distributed = len(sys.argv) > 7
if not distributed:  # two CPU devices, beside the suite's compile flags (tests/conftest.py)
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2").strip()
os.environ["JAX_PLATFORMS"] = "cpu"

import jax  # noqa: E402

if distributed:
    pid, nproc, port = (int(v) for v in sys.argv[7:10])
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=f"localhost:{port}", num_processes=nproc, process_id=pid)

import numpy as np  # noqa: E402

import cameo_mcmc as cm  # noqa: E402
from cameo_mcmc import models  # noqa: E402

model = models.get(model_name)
if kernel.startswith("cameo:"):  # CAMEO with a shared novelty estimator, exploring for half the run
    alg = model.algorithm("cameo", curiosity=kernel[6:], curiosity_weight=5.0, explore_steps=int(steps) // 2,
                          num_episodes=4)
else:
    alg = model.algorithm(kernel, num_episodes=4)
res = cm.sample(alg, jax.random.key(7), num_chains=int(chains), num_steps=int(steps), progress=False,
                devices=jax.devices()[:1] if devices == "one" else None)
leaves = jax.tree.leaves(res.infos)
if jax.process_index() == 0:
    np.savez(out, positions=np.asarray(res.positions), devices=len(jax.devices()),
             processes=jax.process_count(),
             sharded=len(res.positions.sharding.device_set) if hasattr(res.positions, "sharding") else jax.device_count(),
             **{f"info{i}": np.asarray(x) for i, x in enumerate(leaves)})
