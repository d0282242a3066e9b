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
# here): LLVM's backend optimisations cost more to run than the small test programs they speed
# up (test_novelty_cameo.py cold: 108 s with them, 68 s without). XLA's HLO passes, which decide
# the floating-point results, are untouched, so pinned draws stay what they are.
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0").strip()


import pytest  # noqa: E402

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
