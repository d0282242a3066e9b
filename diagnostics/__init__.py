"""ArviZ conversion, summaries, plots and reports (filled in by the diagnostics issue)."""
