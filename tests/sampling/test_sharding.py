"""Chains sharded over devices and processes give the one-device draws."""

import os
import socket
import subprocess
import sys

import numpy as np
import pytest

WORKER = os.path.join(os.path.dirname(__file__), "sharding_worker.py")


def _run(out, *args, env=None):
    return subprocess.Popen([sys.executable, WORKER, str(out), *map(str, args)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _same(a, b):
    """Every MH decision, count and flag identical; floats equal to float32 rounding. Not
    bitwise: XLA compiles each device's program for its own batch of chains and may fuse
    x + sigma z (or a log-sum-exp) into FMAs differently, which moves the last bit."""
    a, b = np.load(a), np.load(b)
    keys = [k for k in a.files if k.startswith(("positions", "info"))]
    assert keys == [k for k in b.files if k.startswith(("positions", "info"))]
    for k in keys:
        if np.issubdtype(a[k].dtype, np.floating):
            np.testing.assert_allclose(a[k], b[k], rtol=1e-5, atol=1e-5, err_msg=k)
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    return a, b


@pytest.fixture(scope="module")
def one_device(tmp_path_factory):
    """Gridworld MCwM, 4 chains x 12 steps on one device: the reference draws."""
    out = tmp_path_factory.mktemp("one") / "one.npz"
    p = _run(out, "gridworld", "mcwm", 4, 12, "one")
    assert p.wait(timeout=300) == 0, p.stdout.read()
    return out


@pytest.mark.parametrize("model,kernel", [("gridworld", "mcwm"), ("gridworld", "de"), ("gridworld", "cameo:counts"),
                                          pytest.param("cartpole", "cameo:rnd", marks=pytest.mark.slow),
                                          pytest.param("cartpole", "mcwm", marks=pytest.mark.slow),
                                          pytest.param("gridworld", "cameo", marks=pytest.mark.slow)])
def test_two_devices_give_the_one_device_draws(tmp_path, model, kernel, one_device):
    """XLA_FLAGS=--xla_force_host_platform_device_count=2: 4 chains on both devices (each runs
    2, shard_map) make the same moves as 4 chains on one device (guards chains getting another
    chain's keys, e.g. split(key, local chains) on each device, or a cross-device early exit
    that changes what a chain simulates: either changes the accept decisions; for CAMEO's shared
    novelty estimator, an update from this device's chains only)."""
    one, two = tmp_path / "one.npz", tmp_path / "two.npz"
    if (model, kernel) == ("gridworld", "mcwm"):
        one = one_device
    for out, devices in ((one, "one"), (two, "all")):
        if out.exists():
            continue
        p = _run(out, model, kernel, 4, 12, devices)
        assert p.wait(timeout=300) == 0, p.stdout.read()
    a, b = _same(one, two)
    assert int(a["sharded"]) == 1 and int(b["sharded"]) == 2 and int(b["devices"]) == 2


def _free_port():
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def test_two_processes_under_jax_distributed_agree_with_one(tmp_path, one_device):
    """Two local processes (jax.distributed.initialize, CPU collectives through gloo), one
    device each, sample 2 x 2 chains together; the draws equal one process sampling the 4."""
    port = _free_port()
    procs = [_run(tmp_path / f"p{i}.npz", "gridworld", "mcwm", 4, 12, "all", i, 2, port)
             for i in range(2)]
    for p in procs:
        assert p.wait(timeout=300) == 0, p.stdout.read()
    a, _ = _same(tmp_path / "p0.npz", one_device)
    assert int(a["processes"]) == 2 and int(a["sharded"]) == 2
