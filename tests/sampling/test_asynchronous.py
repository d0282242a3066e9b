"""Chains that do not wait for each other (sampling.asynchronous): ``sample``'s draws, in another order."""

import jax
import numpy as np
import pytest

import cameo_mcmc as cm
from cameo_mcmc import models
from cameo_mcmc.sampling import asynchronous
from cameo_mcmc.sampling.asynchronous import sample_async


def _agree(a, b) -> np.ndarray:
    """Per chain-step: the same MH decision and episodes, the position equal up to the
    proposal's rounding (x + sigma z rounds in its last bit differently in another batch shape)."""
    pa, pb = np.asarray(a.positions), np.asarray(b.positions)
    close = np.all(np.abs(pa - pb) <= 1e-5 * (1 + np.abs(pa)), axis=-1)
    same = (np.asarray(a.infos.is_accepted) == np.asarray(b.infos.is_accepted)) \
        & (np.asarray(a.infos.env_steps) == np.asarray(b.infos.env_steps)) \
        & (np.asarray(a.infos.proposal_log_estimate) == np.asarray(b.infos.proposal_log_estimate))
    return close & same


CASES = [("cliff", {}), ("cartpole", dict(refresh_current=True)), ("cartpole", dict(correlation=0.9, common_resets=True))]


@pytest.mark.parametrize("name,hyper", CASES, ids=["pm-cliff", "mcwm-cartpole", "correlated-cartpole"])
def test_asynchronous_chains_take_samples_decisions(name, hyper):
    """Every per-chain kernel with a split step, run asynchronously, must take the decisions of
    ``sample`` on the same key: each chain's step k from its own key k, its estimate from the
    same episodes (a chain given another chain's or step's key, or a job's episode written to
    another chain's row, changes decisions and estimates)."""
    model = models.get(name)
    algo = cm.mcwm(model, **{"refresh_current": False, **hyper})
    steps = 30
    ref = cm.sample(algo, jax.random.key(7), num_chains=3, num_steps=steps, progress=False)
    got = sample_async(algo, jax.random.key(7), num_chains=3, num_steps=steps, num_slots=5, chunk=3)
    assert _agree(ref, got).all()
    assert got.metadata["valid_steps"] == int(np.asarray(ref.infos.env_steps).sum())
    assert got.metadata["slot_steps"] >= got.metadata["valid_steps"]


def test_planted_bug_an_estimate_formed_before_its_last_episode_fails():
    """A chain that took its decision one episode early (its N-th episode still running) would
    score a selection of short episodes; the agreement test must catch it (on cartpole, whose
    episodes end one by one: two slots, a decision after every env step)."""
    model = models.get("cartpole")
    algo = cm.mcwm(model, refresh_current=False)
    ref = cm.sample(algo, jax.random.key(7), num_chains=3, num_steps=8, progress=False)
    assert _agree(ref, sample_async(algo, jax.random.key(7), num_chains=3, num_steps=8, num_slots=2, chunk=1)).all()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(asynchronous, "_ready", lambda done, jobs, k, K: (done >= jobs - 1) & (k < K))
        early = sample_async(cm.mcwm(model, refresh_current=False), jax.random.key(7), num_chains=3, num_steps=8,
                             num_slots=2, chunk=1)
    assert not _agree(ref, early).all()


def test_kernels_without_a_split_step_are_refused():
    model = models.get("cliff")
    with pytest.raises(ValueError, match="has no split step"):
        sample_async(cm.cameo(model), jax.random.key(0), num_chains=2, num_steps=2)
