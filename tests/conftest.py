import os

# Tests run on the CPU in float32 and must not grab every core's worth of threads.
os.environ.setdefault("JAX_PLATFORMS", "cpu")
