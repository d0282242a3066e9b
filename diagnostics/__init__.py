"""ArviZ conversion, summaries, plots, behaviour and HTML reports of cameo-mcmc runs."""

from .behaviour import cosine_similarity, count_shortest_paths, greedy_paths, retained
from .best_policies import validated_best
from .draws_on_disk import DrawFolder, load_draws
from .inference_data import load, package_versions, save, to_inference_data
from .report import behaviour_summary, model_from_idata, report
from .summary import moving_target_note, summary_table, theta_spread

__all__ = [
    "DrawFolder", "behaviour_summary", "cosine_similarity", "count_shortest_paths", "greedy_paths", "load", "load_draws",
    "model_from_idata", "moving_target_note", "package_versions", "report", "retained", "save",
    "summary_table", "theta_spread", "to_inference_data", "validated_best",
]
