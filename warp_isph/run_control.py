"""A run's control from outside: SIGINT / SIGTERM as a stop at the next step, and the progress line."""

from __future__ import annotations

import signal
import sys
import time as _time


class StopFlag:
    """SIGINT / SIGTERM stop the run at the next step boundary; a second SIGINT stops at once."""

    def __init__(self):
        self.reason = None
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except ValueError:      # not the main thread: no signal handling
                pass
        return self

    def _handler(self, signum, _frame):
        if self.reason is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.reason = signal.Signals(signum).name

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        return False

    def __call__(self) -> bool:
        return self.reason is not None


def progress_line(enabled: bool):
    if not enabled:
        return lambda *a, **k: None
    last = [0.0]

    def show(t, end, steps, done=False):
        now = _time.monotonic()
        if not done and now - last[0] < 0.25:
            return
        last[0] = now
        frac = min(1.0, t / end) if end > 0 else 1.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r[{bar:<30}] {100 * frac:5.1f} %  t = {t:.4f} / {end:g} s  steps {steps}")
        if done:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show
