"""``sample_budget``: chains run in segments until they have spent the env-step budget; the
overshoot is less than one segment; the MH-step cap stops a run that cannot spend it."""

import jax
import numpy as np

import cameo_mcmc as cm
from cameo_mcmc import models


def test_spends_the_budget_within_one_segment_and_continues_the_chains():
    """The env steps spent reach the budget, by less than one segment's worth more; the draws
    are one chain continued (segment i+1 starts where segment i ended). Fails if the budget
    were per chain instead of in all, or a segment restarted from fresh positions."""
    model = models.get("gridworld")
    algo = model.algorithm("pm", num_episodes=2)
    budget, segment, chains = 3000, 5, 2
    res = cm.sample_budget(algo, jax.random.key(0), num_chains=chains, budget=budget, segment=segment)
    steps = np.asarray(res.infos.env_steps)
    spent = int(steps.sum())
    per_step_max = chains * 2 * model.env.max_steps
    assert budget <= spent < budget + segment * per_step_max
    assert steps.shape[1] % segment == 0 and res.metadata["env_steps"] == spent
    pos, acc = np.asarray(res.positions), np.asarray(res.infos.is_accepted)
    for k in range(segment, steps.shape[1], segment):  # across a segment boundary: rejected -> unchanged
        rejected = ~acc[:, k]
        np.testing.assert_array_equal(pos[rejected, k], pos[rejected, k - 1])


def test_the_step_cap_binds_and_says_how_much_was_spent():
    model = models.get("gridworld")
    res = cm.sample_budget(model.algorithm("pm", num_episodes=2), jax.random.key(1), num_chains=2,
                           budget=10**9, segment=4, max_steps=8)
    assert res.positions.shape[1] == 8 and res.metadata["env_steps"] == int(np.asarray(res.infos.env_steps).sum())


def test_progress_off_a_terminal_is_a_line_a_tenth(capsys):
    """A budget run in many segments whose stderr is a file (a log, CI) prints at most a line
    per tenth of the budget, not one per segment (a comparison's log once had 1131 such lines)."""
    import jax

    import cameo_mcmc as cm
    from cameo_mcmc import models

    algo = cm.mcwm(models.get("cliff"), num_episodes=1)
    r = cm.sample_budget(algo, jax.random.key(0), num_chains=2, budget=20000, segment=1, progress=True)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "env steps" in ln]
    assert r.positions.shape[1] > 11 and 1 <= len(lines) <= 11, (r.positions.shape, len(lines))
