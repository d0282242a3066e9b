"""Convergence summaries from ArviZ (not re-implemented): R-hat, bulk/tail ESS, MCSE.

R-hat is ArviZ's rank-normalised split R-hat; the bulk ESS is the rank-normalised ESS and
the tail ESS the minimum of the ESS of the 5 % and 95 % quantile indicators (ArviZ's
``method="tail"`` with ``prob=(0.05, 0.95)``). A quantity is flagged when R-hat > 1.01 or
its bulk or tail ESS is below 100 per chain.
"""

from __future__ import annotations

import contextlib
import json
import logging
import warnings

import arviz as az
import numpy as np
import pandas as pd

RHAT_MAX = 1.01
ESS_PER_CHAIN_MIN = 100
TAIL_PROB = (0.05, 0.95)


@contextlib.contextmanager
def undefined_is_nan():
    """Around ArviZ's diagnostics: a constant trace (a deterministic policy's return, a chain
    that never moved) has no R-hat or ESS; ArviZ returns NaN for it, which the tables show as
    undefined, and its divide-by-zero RuntimeWarnings are not printed."""
    log = getattr(az, "_log", None) or logging.getLogger("arviz")  # its "Shape validation failed" lines
    level = log.level
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        log.setLevel(logging.ERROR)
        try:
            yield
        finally:
            log.setLevel(level)


def scalar_names(idata: az.InferenceData) -> list[str]:
    """The per-draw scalars of the posterior (everything but theta), numeric ones only (not the
    curiosity term of draws made after CAMEO's exploration phase, 0 there by construction)."""
    out = []
    # after CAMEO's exploration phase the curiosity term is 0 by construction: no diagnostic of it
    annealed = int(idata.posterior.attrs.get("exploration_steps", 0)) > 0
    for name, da in idata.posterior.data_vars.items():
        if name != "theta" and da.ndim == 2 and np.issubdtype(da.dtype, np.number) \
                and not (annealed and name == "curiosity_error"):
            out.append(name)
    return out


def summary_table(idata: az.InferenceData) -> pd.DataFrame:
    """mean, sd, MCSE, bulk/tail ESS and R-hat of the per-draw scalars, with flags."""
    names = scalar_names(idata)
    post = idata.posterior[names]
    with undefined_is_nan():
        table = az.summary(post, kind="all", round_to="none")
        table["ess_tail"] = [float(az.ess(post[n], method="tail", prob=TAIL_PROB)[n]) for n in table.index]
    chains = idata.posterior.sizes["chain"]
    table["flag"] = [
        _flag(row.r_hat, row.ess_bulk, row.ess_tail, chains) for row in table.itertuples()
    ]
    return table


def _flag(rhat, ess_bulk, ess_tail, chains) -> str:
    if not np.isfinite(rhat):
        return "R-hat undefined (a constant or non-finite trace)"
    notes = []
    if rhat > RHAT_MAX:
        notes.append(f"R-hat > {RHAT_MAX}")
    if not np.isfinite(ess_bulk) or min(ess_bulk, ess_tail) < ESS_PER_CHAIN_MIN * chains:
        notes.append(f"ESS < {ESS_PER_CHAIN_MIN}/chain")
    return "; ".join(notes)


THETA_DRAWS = 2000  # theta_spread's draws per chain at most


def theta_spread(idata: az.InferenceData, max_draws: int | None = THETA_DRAWS) -> pd.DataFrame:
    """min / median / max over theta's components of R-hat, bulk ESS and tail ESS.

    On chains longer than ``max_draws`` the diagnostics are of every k-th draw (k the least
    that leaves at most ``max_draws``; ``attrs["thinned_by"]``), a fraction of the time of
    every draw on long runs (docs/benchmarks.md). The ESS of a thinned chain is at
    most its length, and at most the full chain's ESS (about it when the autocorrelation
    spans many draws, as where the flag matters); ``max_draws=None`` uses every draw."""
    theta = idata.posterior[["theta"]]
    n = theta.sizes["draw"]
    k = 1 if max_draws is None or n <= max_draws else -(-n // max_draws)
    theta = theta.isel(draw=slice(None, None, k))
    with undefined_is_nan():
        rhat = az.rhat(theta)["theta"].values
        bulk = az.ess(theta, method="bulk")["theta"].values
        tail = az.ess(theta, method="tail", prob=TAIL_PROB)["theta"].values
    rows = {}
    with undefined_is_nan():  # every component constant: the spread is undefined too
        for label, v in (("r_hat", rhat), ("ess_bulk", bulk), ("ess_tail", tail)):
            rows[label] = {"min": np.nanmin(v), "median": np.nanmedian(v), "max": np.nanmax(v)}
    out = pd.DataFrame(rows).T
    chains = idata.posterior.sizes["chain"]
    out["flagged components"] = [
        int(np.sum(~(rhat <= RHAT_MAX))),
        int(np.sum(~(bulk >= ESS_PER_CHAIN_MIN * chains))),
        int(np.sum(~(tail >= ESS_PER_CHAIN_MIN * chains))),
    ]
    out.attrs["thinned_by"] = k
    return out


def moving_target_note(idata: az.InferenceData) -> str:
    """The caveat next to CAMEO's R-hat: its target moves while Phi trains."""
    attrs = idata.posterior.attrs
    if attrs.get("kernel") not in ("cameo", "cameo-paper", "cameo-novelty", "pt-cameo"):  # "cameo": runs saved before
        return ""
    explore = int(attrs.get("exploration_steps", 0))
    if explore:
        return (f"CAMEO explored with its curiosity term for the first {explore} steps (warmup, in the "
                f"warmup groups, not in these diagnostics); the curiosity weight is 0 from step {explore} "
                f"on, where the chains are exact pseudo-marginal chains of p(θ) E[exp(G/T)]: R-hat and "
                f"ESS describe that fixed target.")
    if int(attrs.get("target_moves", 0)) and "curiosity_weight" in idata.sample_stats:
        return ("CAMEO's curiosity weight never reached 0 in this run (an always-on or unfinished "
                "exploration phase): the target moves with the novelty estimator, so R-hat and ESS "
                "describe an adaptive chain, not a fixed posterior.")
    fa = int(attrs.get("freeze_after", -1))
    if not int(attrs.get("target_moves", 0)):
        return "CAMEO without a curiosity network: the target is fixed."
    if fa >= 0:
        return (f"CAMEO's target moves while the curiosity network trains: here it trained for "
                f"the first {fa} steps and was frozen after (freeze_after={fa}); diagnostics of "
                f"the draws after step {fa} describe a fixed target.")
    return ("CAMEO's target moves while the curiosity network trains (adaptive MCMC, "
            "freeze_after not used): R-hat and ESS describe how the chains mix along a moving "
            "target, not convergence to a fixed posterior.")


def tempering_table(idata: az.InferenceData) -> pd.DataFrame:
    """Per level of a parallel-tempering run (``pt-*`` kernels): beta, the local moves'
    acceptance, the mean return of the level's current point, and the swap rate of the pair
    (level, level + 1), averaged over chains and draws; with scales adapted in the ladder's
    rounds (``--level-acceptance``) also each level's proposal scale (a multiple of sigma)."""
    st = idata.sample_stats
    if "swap_rate" not in st:
        return pd.DataFrame()
    betas = np.asarray(st["level"].values, float)
    swap = st["swap_rate"].mean(("chain", "draw")).values
    table = pd.DataFrame({
        "beta": betas,
        "local acceptance": st["level_acceptance_rate"].mean(("chain", "draw")).values,
        "mean return": st["level_mean_return"].mean(("chain", "draw")).values,
        "swap rate to next": np.append(swap, np.nan),
    }, index=pd.Index(range(len(betas)), name="level"))
    adapted = json.loads(idata.posterior.attrs.get("tempering_adaptation", "{}"))
    if adapted.get("level_acceptance") is not None and len(adapted.get("scales", [])) == len(betas):
        table["scale"] = adapted["scales"]
    return table


def round_trips(idata: az.InferenceData) -> np.ndarray:
    """Round trips (beta_1 -> beta_K -> beta_1) completed per chain's ladder by the end."""
    return idata.sample_stats["round_trips"].isel(draw=-1).values


def acceptance(idata: az.InferenceData) -> np.ndarray:
    """Acceptance rate per chain (a tempered SMC population's: its particles' accepted share of
    the moves at the target; their ``is_accepted`` marks the distinct particles)."""
    if "smc_levels" in idata.groups():
        return idata.sample_stats["acceptance_rate"].mean("draw").values
    return idata.sample_stats["is_accepted"].mean("draw").values
