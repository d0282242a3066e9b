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
