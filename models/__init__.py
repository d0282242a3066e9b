"""The paper's four problems, ready to sample (filled in by the samplers issue)."""
