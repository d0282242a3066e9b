"""Running kernels: many chains in one compiled program (``driver.sample``), to an env-step
budget, with checkpoints, sharded over devices; parallel tempering's ladder adaptation."""
