"""What a run gives back: ``RunResult`` (summary, probes, folder) and ``RunUnstable``."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


class RunUnstable(RuntimeError):
    """The run went unstable; the message says what and where."""


@dataclass
class RunResult:
    summary: dict
    probes: dict[str, np.ndarray] = field(default_factory=dict)
    out: Path | None = None
    #: forces.csv by column (``output.forces``; empty when off)
    forces: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def status(self) -> str:
        return self.summary["status"]

    @property
    def exit_code(self) -> int:
        """The CLI's exit code for this run: 0 completed, 1 unstable or failed, 130/143 interrupted."""
        from emps.runtime.interrupt import EXIT_CODES

        status = self.summary["status"]
        if status == "completed":
            return 0
        if status == "interrupted":
            import signal

            return EXIT_CODES.get(getattr(signal, self.summary.get("signal") or "SIGINT"), 130)
        return 1
