import os
import tempfile

# Tests run on the CPU in float32 and must not grab every core's worth of threads.
os.environ.setdefault("JAX_PLATFORMS", "cpu")
# Many tests build the same programs (rollouts, kernels) from fresh Python closures, and the
# two xdist workers build the same ones: JAX's persistent compilation cache (keyed by the
# program itself, so never stale) lets them compile once. It starts empty on a clean CI clone.
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(tempfile.gettempdir(), "cameo-mcmc-test-jax-cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")
# On a clean clone most of the suite's time is XLA compiling (about 30 min cold against 5 warm
# here, 2 cores): the tests' programs are compiled once and run for a few steps, so XLA's CPU
# backend is told to compile fast and run slower: LLVM's optimisations off and the older,
# quicker-to-compile fusion emitters (one CAMEO step on cartpole: 15.9 s to compile by default,
# 4.0 s so, running 3x slower; tests/kernels/test_cameo.py cold: 188 s against 80 s). The
# pinned draws (tests/test_pinned_draws.py) are the same bits under either setting.
# A user's or a benchmark's XLA_FLAGS are left as they are. A test of a property that rests on
# the compiler's choices (two different programs giving the same bits) is marked
# ``default_compiler`` and runs in a subprocess under XLA's default settings, what users get; so
# does a test whose time is running a few programs, not compiling many (the README's 4 x 3000-step
# mountain car: 86 s so against 136 s under the fast flags, a fresh cache each).
FAST_COMPILE_FLAGS = "--xla_backend_optimization_level=0 --xla_cpu_use_fusion_emitters=false"
if "XLA_FLAGS" not in os.environ:
    os.environ["XLA_FLAGS"] = FAST_COMPILE_FLAGS


import subprocess  # noqa: E402
import sys  # noqa: E402

import pytest  # noqa: E402


def pytest_configure(config):
    config.addinivalue_line("markers", "default_compiler: runs under XLA's default CPU compiler settings "
                                       "(in a subprocess when the suite's fast-compile flags are set)")


_DEFAULT_COMPILER_RUNS: dict = {}  # nodeid -> (passed, report), per module run once per worker


def _run_under_default_compiler(item) -> None:
    """Every ``default_compiler`` test of the item's module, in one fresh interpreter with XLA's
    defaults (its persistent cache entries are keyed by the flags, never shared with the
    suite's); each test's outcome read from that run's JUnit XML."""
    import xml.etree.ElementTree as ET

    nodeids = [i.nodeid for i in item.session.items
               if i.fspath == item.fspath and i.get_closest_marker("default_compiler") is not None]
    with tempfile.TemporaryDirectory() as tmp:
        xml = os.path.join(tmp, "junit.xml")
        r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n0", "-p", "no:cacheprovider",
                            f"--junitxml={xml}", *nodeids], cwd=str(item.config.rootpath),
                           env={**os.environ, "XLA_FLAGS": ""}, capture_output=True, text=True, timeout=1200)
        cases = ET.parse(xml).getroot().iter("testcase") if os.path.exists(xml) else []
        for case in cases:
            bad = case.find("failure") if case.find("failure") is not None else case.find("error")
            name = case.get("name")
            for nodeid in nodeids:
                if nodeid.split("::")[-1] == name:
                    _DEFAULT_COMPILER_RUNS[nodeid] = (bad is None, "" if bad is None else (bad.text or "")[-4000:])
    for nodeid in nodeids:
        _DEFAULT_COMPILER_RUNS.setdefault(nodeid, (False, f"no result:\n{r.stdout[-3000:]}{r.stderr[-2000:]}"))


# The modules whose tests run for half a minute or more each (subprocesses, Brax's compiles, the
# README's runs) go first: xdist hands each worker a contiguous share of the collection, and a
# minute-long test left at the end of one share runs alone while the other worker idles (the
# README's mountain car ran last in a profiled cold run). Otherwise the collection order is kept.
FIRST_MODULES = ("tests/test_examples.py", "tests/cli/test_first_run.py", "tests/sampling/test_sharding.py",
                 "tests/envs/test_brax_adapter.py", "tests/test_continuous_control.py")


def pytest_collection_modifyitems(config, items):
    rank = {m: i for i, m in enumerate(FIRST_MODULES)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))


def pytest_pyfunc_call(pyfuncitem):
    """A ``default_compiler`` test, under the suite's fast-compile flags, passes or fails with
    its run under XLA's defaults (``_run_under_default_compiler``)."""
    if pyfuncitem.get_closest_marker("default_compiler") is None or os.environ.get("XLA_FLAGS") != FAST_COMPILE_FLAGS:
        return None
    if pyfuncitem.nodeid not in _DEFAULT_COMPILER_RUNS:
        _run_under_default_compiler(pyfuncitem)
    passed, report = _DEFAULT_COMPILER_RUNS[pyfuncitem.nodeid]
    if not passed:
        pytest.fail(f"under XLA's default compiler settings:\n{report}", pytrace=False)
    return True

# Every compiled XLA program maps ~3 memory regions and a worker keeps them while its jit caches
# hold the program: a worker that compiled ~20k programs reaches the kernel's vm.max_map_count
# (65530) and the next mmap fails inside XLA as a segfault. Between test modules, a worker whose
# maps pass MAX_MAPS drops its compiled programs (the persistent cache makes them cheap again).
MAX_MAPS = 30_000


def _num_maps() -> int:
    try:
        with open(f"/proc/{os.getpid()}/maps") as f:
            return sum(1 for _ in f)
    except OSError:  # not Linux: no such limit to watch
        return 0


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    yield
    if _num_maps() > MAX_MAPS:
        import jax

        jax.clear_caches()
