"""The reproduction study of the paper's experiments (``cameo-mcmc reproduce``): above the
library, never imported by it."""
