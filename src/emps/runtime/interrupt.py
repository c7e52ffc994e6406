"""Ctrl-C and SIGTERM during a run: finish the step, checkpoint, stop cleanly.

Inside ``with StopRequest() as stop:`` the first SIGINT or SIGTERM only sets ``stop.signum``; the
time loop looks at it after every step and ends the run with a checkpoint and the summary status
``interrupted``. A second signal raises ``KeyboardInterrupt`` at once (for a user who does not want
to wait); the run then ends without a new checkpoint and resumes from the last one. Handlers are
installed only in the main thread (Python delivers signals there) and restored on exit.
"""

from __future__ import annotations

import signal
import threading

EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


class StopRequest:
    def __init__(self):
        self.signum: int | None = None
        self._old: dict[int, object] = {}

    @property
    def name(self) -> str | None:
        return signal.Signals(self.signum).name if self.signum is not None else None

    def request(self, signum: int = signal.SIGINT) -> None:
        """Ask the loop to stop after the current step (what the signal handler does)."""
        self.signum = signum

    def _handler(self, signum, frame):
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            for s in EXIT_CODES:
                self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()
