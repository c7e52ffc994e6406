"""A writer thread: output files (VTU, pictures) are written while the time loop goes on.

The fast engine's compiled driver releases the GIL, so files written here overlap with the
computation instead of adding to it. Jobs run in the order they were submitted; the caller hands
over copies of the data. ``close`` waits for the queue to drain and re-raises the first error.
"""

from __future__ import annotations

import queue
import threading


class BackgroundWriter:
    def __init__(self):
        self._q: queue.Queue = queue.Queue()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="emps-writer", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            job = self._q.get()
            if job is None:
                return
            if self._error is None:
                fn, args = job
                try:
                    fn(*args)
                except BaseException as e:  # noqa: BLE001 - re-raised in close()
                    self._error = e

    def submit(self, fn, *args) -> None:
        if self._error is not None:
            raise self._error
        self._q.put((fn, args))

    def close(self) -> None:
        """Wait until every submitted job has run; raise the first error of any."""
        if self._thread.is_alive():
            self._q.put(None)
            self._thread.join()
        if self._error is not None:
            raise self._error
