"""One self-contained HTML report of a run: summaries, the paper's figures, diversity, risk.

Images are embedded as base64 PNG, so the file opens offline and can be mailed around.
"""

from __future__ import annotations

import base64
import html
import io
import json
import os

import jax
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from cameo_mcmc import models
from cameo_mcmc.envs.grids import GridWorld
from cameo_mcmc.files import atomic_write

from . import behaviour as bh
from . import behaviour_views as bv
from . import plots
from .best_policies import validated_best
from .comparison import comparison_row, comparison_table  # noqa: F401  (re-exported)
from .retained import behaviour_summary, chain_finals, default_burn_in, goal_paths_table  # noqa: F401  (re-exported)
from .summary import acceptance, moving_target_note, round_trips, summary_table, tempering_table, theta_spread


def model_from_idata(idata):
    """Rebuild the model a run sampled from its attrs (``models.rebuild``; None for one's own)."""
    return models.rebuild(idata.posterior.attrs)


def behaviour_section(model, s: dict, seed: int = 0) -> str:
    """"What the policies do": distinct grid paths drawn, or for the control tasks one episode
    of each distinct policy in state space and a GIF of the most different pair."""

    env = model.env
    parts = ["<h2>What the policies do</h2>"]
    if isinstance(env, GridWorld):
        at_goal = [p for p in s["paths"] if p[-1] == env.goal]
        uniq = sorted(set(at_goal), key=lambda p: (len(p), p))
        if not uniq:
            return parts[0] + "<p>No retained policy's greedy path reaches the goal.</p>"
        parts.append(f"<p>Each distinct greedy path to the goal among the retained policies "
                     f"({len(uniq)}; at most 12 drawn).</p>")
        parts.append(_img(bv.paths_figure(env, uniq, [at_goal.count(p) for p in uniq]),
                          "Distinct goal paths of the retained policies (hazards in red)"))
        return "".join(parts)
    prof, visits = s["profile"], s["behaviour"].visits
    order = np.argsort(-prof["mean"], kind="stable")
    idx = bv.distinct(order, visits)
    labels = [f"#{i}: mean {prof['mean'][i]:.0f}, fails {prof['failure_prob'][i]:.0%}" for i in idx]
    eps = bv.episodes(model, s["thetas"][idx], jax.random.fold_in(jax.random.key(seed), 12))
    parts.append(f"<p>{len(idx)} distinct behaviours among the {s['retained']} analysed policies (one per "
                 f"visitation law at Jensen-Shannon distance ≥ 0.2, best mean return first, as "
                 f"<code>cameo-mcmc export</code> selects them); one fresh episode of each.</p>")
    parts.append(_img(bv.trajectories_figure(model, eps, labels),
                      "State-space trajectories of the distinct policies"))
    kinds = bh.continuous_behaviour(model, s["thetas"])
    if kinds:
        counts = pd.Series(kinds).value_counts()
        parts.append("<p>Behaviours of the analysed policies' mean actions from the task's standard start (first "
                     "move and reversals before the goal, <code>behaviour.continuous_behaviour</code>): "
                     + ", ".join(f"<code>{html.escape(k)}</code> × {n}" for k, n in counts.items()) + ".</p>")
    if len(idx) < 2:
        parts.append("<p>Only one distinct behaviour: no pair to animate.</p>")
        return "".join(parts)
    a, b, d = bv.most_different_pair(visits, idx)
    gif = bv.animation_gif(model, eps[idx.index(a)], eps[idx.index(b)],
                           (labels[idx.index(a)], labels[idx.index(b)]))
    if gif is None:
        return "".join(parts)
    alt = f"The most different pair (JS distance of visitation {d:.2f}), one episode each"
    parts.append(f'<figure><img alt="{html.escape(alt)}" class="animation" '
                 f'src="data:image/gif;base64,{base64.b64encode(gif).decode("ascii")}">'
                 f"<figcaption>{html.escape(alt)}</figcaption></figure>")
    return "".join(parts)


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _img(fig, alt: str) -> str:
    return (f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{_png(fig)}">'
            f'<figcaption>{html.escape(alt)}</figcaption></figure>')


def _table(df: pd.DataFrame, fmt="{:.4g}") -> str:
    body = df.to_html(float_format=lambda v: fmt.format(v), border=0, classes="t", na_rep="–")
    return f'<div style="overflow-x:auto">{body}</div>'


CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
h1{font-size:1.5em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table.t{border-collapse:collapse;font-size:.85em;margin:.6em 0}
table.t td,table.t th{padding:.2em .6em;border-bottom:1px solid #eee;text-align:right}
.note{background:#fff6e0;border-left:4px solid #e0a000;padding:.5em 1em;margin:.6em 0}
figure{margin:1em 0}figure img{max-width:100%}figcaption{font-size:.8em;color:#555}code{background:#f3f3f3;padding:0 .2em}"""

LOAD_CHECK = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute('data-images-loaded', ok + '/' + imgs.length);
});
</script>"""


def _figure(make, alt: str) -> str:
    """The figure ``make()`` draws, or a note saying why it could not be drawn."""
    try:
        fig = make()
    except Exception as e:  # noqa: BLE001 - one figure must not cost the report
        return (f'<div class="note">Not drawn: {html.escape(alt)} ({html.escape(type(e).__name__)}: '
                f'{html.escape(str(e)[:200])})</div>')
    return _img(fig, alt)


def _guarded(title: str, make) -> list[str]:
    """A section's parts, or its heading and a note saying why it could not be built."""
    try:
        return make()
    except Exception as e:  # noqa: BLE001 - one section must not cost the report
        return [f"<h2>{html.escape(title)}</h2>",
                f'<div class="note">This section could not be built ({html.escape(type(e).__name__)}: '
                f'{html.escape(str(e)[:200])}).</div>']


def _header(idata) -> list[str]:
    attrs = idata.posterior.attrs
    hyper = json.loads(attrs.get("hyperparameters", "{}"))
    env_steps = int(idata.sample_stats["env_steps"].values.sum()) if "env_steps" in idata.sample_stats else -1
    return [f"<h1>cameo-mcmc: {html.escape(str(attrs.get('kernel')))} on "
            f"{html.escape(str(attrs.get('model')))}</h1>",
            f"<p>{attrs.get('num_chains')} chains × {attrs.get('num_steps')} steps, "
            f"{env_steps:,} env steps, {float(attrs.get('wall_time_s', float('nan'))):.1f} s of sampling, "
            f"seed {attrs.get('seed')}.</p><p>Hyperparameters: <code>{html.escape(json.dumps(hyper))}</code></p>"
            f"<p>Package versions: <code>{html.escape(attrs.get('package_versions', ''))}</code></p>"]


def _convergence(idata) -> list[str]:
    parts = ["<h2>Convergence (ArviZ)</h2>"]
    note = moving_target_note(idata)
    if note:
        parts.append(f'<div class="note">{html.escape(note)}</div>')
    parts.append("<p>Rank-normalised split R-hat, bulk ESS and tail ESS (5 % / 95 % quantiles) "
                 "of the per-draw scalars; flagged when R-hat &gt; 1.01 or ESS &lt; 100 per chain; "
                 "undefined (NaN) for a constant trace.</p>")
    parts.append(_table(summary_table(idata)))
    spread = theta_spread(idata)
    thin = spread.attrs["thinned_by"]
    parts.append("<p>Spread over the components of θ" + (f" (of every {thin}th draw)" if thin > 1 else "")
                 + ":</p>" + _table(spread))
    acc = acceptance(idata)
    parts.append("<p>Acceptance rate per chain: " + ", ".join(f"{a:.3f}" for a in acc) + "</p>")
    return parts


def _tempering(idata) -> list[str]:
    levels = tempering_table(idata)
    if not len(levels):
        return []
    trips = round_trips(idata)
    parts = ["<h2>Parallel tempering</h2>",
             f"<p>Non-reversible parallel tempering: {len(levels)} levels per chain, level k targets "
             f"p(θ) E[exp(β_k G / T)]; the chains above are the β = 1 replicas. Swap rate: mean "
             f"min(1, swap ratio) of each adjacent pair. Round trips (β_1 → β_K → β_1, a replica "
             f"crossing the whole ladder and back) per chain: {', '.join(str(int(t)) for t in trips)} "
             f"(total {int(trips.sum())}).</p>"]
    adapted = idata.posterior.attrs.get("tempering_adaptation")
    if adapted:
        parts.append(f"<p>Ladder adaptation (preliminary rounds, draws discarded): "
                     f"<code>{html.escape(adapted)}</code></p>")
    parts.append(_table(levels))
    return parts


def _smc(idata) -> list[str]:
    if "smc_levels" not in idata.groups():
        return []
    from . import smc_levels

    return ["<h2>Tempered SMC</h2>",
            "<p>Each chain is an independent population annealed from q0 to the target; its draws are the "
            "final particles. Per population: the levels, the growths of the episodes, the rounds of moves "
            "at the target, the last temperature, acceptance and distinct particles, the log-evidence.</p>",
            _table(smc_levels.levels_table(idata)),
            _figure(lambda: smc_levels.levels_figure(idata), "Temperature path, acceptance and ESS by level")]


def _finals(idata, model, seed: int) -> list[str]:
    hyper = json.loads(idata.posterior.attrs.get("hyperparameters", "{}"))
    finals = chain_finals(idata, model, seed=seed)
    parts = ["<h2>Final policy of each chain</h2>",
             f"<p>Each chain's last θ on 100 fresh episodes. <i>Solved in mean</i>: mean return ≥ "
             f"{model.solved_threshold:g} (the model's threshold); <i>solved in its best episode</i>: the best "
             f"of those episodes reaches it. The target E[exp(G/T)] (T = "
             f"{hyper.get('temperature', '?')}) is risk-seeking: a policy can win on its best episode and "
             f"fail in mean. Solved in mean: <b>{int(finals['solved_in_mean'].sum())} of {len(finals)}</b> "
             f"chains; in the best episode: {int(finals['solved_best_episode'].sum())} of {len(finals)}.</p>",
             _table(finals)]
    if "greedy_path" in finals:
        parts.append("<p>Goal paths of the final policies (greedy actions):</p>"
                     + _table(goal_paths_table(model.env, finals.attrs["paths"])))
    best = validated_best(idata, model, seed=seed)
    per = "for each greedy path to the goal" if "path" in best else "of all the retained draws"
    parts.append(f"<h3>The best retained policy, validated</h3><p>The retained draw with the best mean return "
                 f"{per}, chosen on 100 fresh episodes and scored on 100 others: the selection's mean is the "
                 f"maximum of many noisy means (biased up), the validated one is not. Beside the posterior's "
                 f"draws and the final policies, not in their place.</p>"
                 + (_table(best) if len(best) else "<p>None (no accepted draw after the burn-in"
                    + (" reaches the goal" if "path" in best.columns else "") + ").</p>"))
    return parts


def _chains(idata) -> list[str]:
    return ["<h2>Chains</h2>",
            _figure(lambda: plots.chain_curves(idata), "Return of every new θ and of the current policy, "
                    "count of retained θ, prediction error (paper Figs. 1 and 3)"),
            _figure(lambda: plots.trace(idata), "Trace of the per-draw scalars"),
            _figure(lambda: plots.autocorrelation(idata), "Autocorrelation (chains combined)")]


def _retained(idata, model, s: dict, num_episodes: int, seed: int) -> list[str]:
    parts = ["<h2>Retained policies: diversity and risk</h2>"]
    if s["retained"] == 0:
        return parts + ["<p>No accepted point after burn-in: no retained policy to analyse.</p>"]
    parts.append(
        f"<p>{s['retained_total']} retained (accepted) θ in the "
        f"{'draws after the exploration phase' if default_burn_in(idata) == 0 else 'second half of the chains'}; "
        f"{s['retained']} analysed with {num_episodes} fresh episodes each. "
        f"Solved (mean return ≥ {model.solved_threshold:g}): <b>{s['solved_fraction']:.0%}</b>; "
        f"mean return {s['mean_return']:.2f}.</p>")
    div = pd.DataFrame({
        "value": [s["mean_cosine"], s["js_distance"], s["behaviour_logdet"], s["cvar10"],
                  s["failure_prob"], s["path_length"]],
    }, index=["mean pairwise cosine similarity of θ", "mean pairwise Jensen-Shannon distance of visitation",
              "log det of the behaviour kernel (DvD)", "mean CVaR 10 % of the return",
              "mean failure probability", "mean episode length"])
    parts.append(_table(div))
    if "paths" in s:
        parts.append(
            f"<p>Greedy paths: {s['distinct_goal_paths']} distinct paths reach the goal, "
            f"{s['distinct_optimal_paths']} within one move of optimal, "
            f"{s['distinct_shortest_paths']} of the {s['shortest_paths']} shortest "
            f"({s['shortest_moves']} moves). Among the distinct goal paths: "
            f"{s['path_risk']['edge']} walk along the hazard (edge), "
            f"{s['path_risk']['safe']} keep away (safe).</p>")
        parts.append("<p>The distinct goal paths of the retained policies:</p>"
                     + _table(goal_paths_table(model.env, s["paths"])))
        parts.append(_figure(lambda: plots.visitation_heatmap(model.env, s["behaviour"].visits, s["retained"]),
                             "State-visitation frequency over retained policies (paper Fig. 5)"))
    elif model.env.continuous:
        parts.append(_figure(lambda: plots.plane_visitation_heatmap(model.env, s["behaviour"].visits, s["retained"]),
                             "State-visitation frequency over retained policies, in the task's state plane"))
    prof = s["profile"]
    q = pd.DataFrame({k: prof[k] for k in ("mean", "q05", "median", "q95", "cvar10", "failure_prob", "path_length")})
    parts.append("<p>Risk profiles of the retained policies (quantiles over policies):</p>")
    parts.append(_table(q.quantile([0.0, 0.25, 0.5, 0.75, 1.0]).rename_axis("quantile")))
    parts.append(_figure(lambda: plots.risk_scatter(prof), "Risk profile of each retained policy"))
    parts.append(_figure(lambda: plots.cosine_heatmap(s["similarity"]),
                         "Cosine similarity between retained θ (paper Figs. 2 and 4)"))
    parts.append(behaviour_section(model, s, seed))
    return parts


def _comparison(idata, comparison) -> list[str]:
    kernel = idata.posterior.attrs.get("kernel")
    parts = [f"<h2>{html.escape(str(kernel))} vs MCwM</h2>",
             "<p>Same env-step budget for each kernel.</p>" + _table(comparison_table(comparison))]
    note = moving_target_note(idata)
    if note:
        parts.append(f'<div class="note">{html.escape(note)}</div>')
    return parts


def report(idata, path: str | os.PathLike, *, comparison: list[dict] | None = None,
           num_episodes: int = 30, max_policies: int = 100, seed: int = 0,
           summary: dict | None = None, model=None) -> str:
    """Write the HTML report of ``idata`` to ``path`` (atomically) and return the path.
    ``summary``: a ``behaviour_summary`` of this run already computed (same sizes and seed).
    ``model``: the run's (default: rebuilt from its attrs; a user's network must be given).
    A section or figure that cannot be built says so in the report instead of failing it."""
    model = model if model is not None else model_from_idata(idata)
    parts = _header(idata)
    parts += _guarded("Convergence (ArviZ)", lambda: _convergence(idata))
    parts += _guarded("Parallel tempering", lambda: _tempering(idata))
    parts += _guarded("Tempered SMC", lambda: _smc(idata))
    if model is not None:
        parts += _guarded("Final policy of each chain", lambda: _finals(idata, model, seed))
    parts += _chains(idata)
    if model is None:
        parts += ["<h2>Retained policies: diversity and risk</h2>",
                  "<p>Unknown model (pass model= for a model of one's own): no behavioural analysis.</p>"]
    else:
        def retained():
            s = summary if summary is not None else behaviour_summary(
                idata, model, num_episodes=num_episodes, max_policies=max_policies, seed=seed)
            return _retained(idata, model, s, num_episodes, seed)

        parts += _guarded("Retained policies: diversity and risk", retained)
    if comparison:
        parts += _guarded("Comparison", lambda: _comparison(idata, comparison))
    doc = (f"<!doctype html><html><head><meta charset='utf-8'><title>cameo-mcmc report</title>"
           f"<style>{CSS}</style></head><body>{''.join(parts)}{LOAD_CHECK}</body></html>")

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(doc)

    return atomic_write(path, write, ".html")
