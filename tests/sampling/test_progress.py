"""The progress bar: the compiled program's callback advances the active bar to the step it
reports (not by one per call), a resumed run starts at its steps done, and no bar is safe."""

from cameo_mcmc.sampling import progress


def test_update_sets_the_bar_to_the_reported_step_and_skip_to_resumes():
    """Fails if ``update`` added one per call (callbacks fire every ``every`` steps) or a resume
    restarted the bar at 0."""
    bar = progress.Progress(100, "test", enabled=True)
    progress.ACTIVE[0] = bar
    try:
        progress.update(9)
        progress.update(49)
        assert bar.bar.n == 50
        resumed = progress.Progress(100, "test", enabled=True)
        resumed.skip_to(30)
        assert resumed.bar.n == 30 and bar.every == 1
        off = progress.Progress(1000, "test", enabled=False)
        progress.ACTIVE[0] = off
        progress.update(3)
        off.skip_to(5)
        off.close()
        assert off.bar is None and off.every == 10
    finally:
        progress.ACTIVE[0] = None
        bar.close()
