"""A tqdm progress bar advanced from inside the compiled scan through ``jax.debug.callback``.

The compiled program calls the module-level ``update``, never a per-call bar, so later
``sample`` calls with the same algorithm and sizes reuse the program (bar or no bar)."""

from __future__ import annotations

from tqdm.auto import tqdm


class Progress:
    def __init__(self, total: int, desc: str, enabled: bool):
        self.bar = tqdm(total=total, desc=desc, unit="step", dynamic_ncols=True) if enabled else None
        self.every = max(1, total // 100)

    def update(self, i) -> None:
        if self.bar is not None:
            self.bar.update(int(i) + 1 - self.bar.n)

    def skip_to(self, done: int) -> None:
        """A resumed run starts its bar at the steps already done."""
        if self.bar is not None and done:
            self.bar.update(done)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


ACTIVE: list = [None]  # the bar of the sample() call now running (one at a time per process)


def update(i) -> None:
    """The compiled program's progress callback."""
    bar = ACTIVE[0]
    if bar is not None:
        bar.update(i)
