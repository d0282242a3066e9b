"""The MCMC kernels, BlackJAX-shaped: the shared MH acceptance and info core (``base``), the
pseudo-marginal / MCwM kernel, CAMEO, parallel tempering, differential-evolution population
moves, and the registry of their names."""
