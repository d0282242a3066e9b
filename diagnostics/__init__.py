"""ArviZ conversion, summaries, plots, behaviour and HTML reports of cameo-mcmc runs."""

from .behaviour import cosine_similarity, count_shortest_paths, greedy_paths, retained
from .inference_data import load, package_versions, save, to_inference_data
from .report import behaviour_summary, model_from_idata, report
from .summary import moving_target_note, summary_table, theta_spread

__all__ = [
    "behaviour_summary", "cosine_similarity", "count_shortest_paths", "greedy_paths", "load",
    "model_from_idata", "moving_target_note", "package_versions", "report", "retained", "save",
    "summary_table", "theta_spread", "to_inference_data",
]
