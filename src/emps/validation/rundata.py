"""A finished (or stopped) run read back from its folder: the case, the summary, the probes, the wall
forces (``forces.csv``, when the case writes it) and the particle frames of its VTU output."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from emps.case.schema import Case, CaseError, load_resolved
from emps.outputs import runfolder as rf
from emps.outputs.vtu import read_vtu_points
from emps.runtime.simulation import read_probes


@dataclass
class RunData:
    run_dir: Path
    case: Case
    summary: dict
    probes: dict[str, np.ndarray]
    #: forces.csv by column (``output.forces``; empty when the run wrote none)
    forces: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def load(cls, run_dir: str | Path) -> RunData:
        """Read ``summary.json`` and ``probes.csv`` of an emps run folder; CaseError if it is not one."""
        run_dir = Path(run_dir)
        s_path = run_dir / rf.SUMMARY
        try:
            summary = json.loads(s_path.read_text(encoding="utf-8"))
            params = summary["parameters"]
        except FileNotFoundError:
            raise CaseError(f"--from '{run_dir}': no summary.json there (not an emps run folder)") from None
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise CaseError(f"--from '{run_dir}': summary.json cannot be read: {e}") from None
        try:
            case = load_resolved(params)  # (a run of an older version too)
        except CaseError as e:
            raise CaseError(f"--from '{run_dir}': its parameters are not a valid case: {e}") from None
        try:
            probes = read_probes(run_dir)
        except (OSError, ValueError) as e:
            raise CaseError(f"--from '{run_dir}': probes.csv cannot be read: {e}") from None
        forces = {}
        if (run_dir / rf.FORCES).is_file():
            try:
                forces = read_probes(run_dir / rf.FORCES)
            except (OSError, ValueError) as e:
                raise CaseError(f"--from '{run_dir}': forces.csv cannot be read: {e}") from None
        return cls(run_dir, case, summary, probes, forces)

    @property
    def status(self) -> str:
        return self.summary.get("status", "unknown")

    def frames(self) -> list[tuple[float, Path]]:
        """(time s, path) of every VTU frame listed in ``particles.pvd``, in time order."""
        pvd = self.run_dir / rf.PVD if self.run_dir is not None else None
        if pvd is None or not pvd.exists():
            return []
        text = pvd.read_text(encoding="utf-8")
        out = [(float(t), self.run_dir / f) for t, f in re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', text)]
        return [(t, p) for t, p in sorted(out) if p.exists()]

    def frame(self, path: Path) -> Frame:
        x, fields = read_vtu_points(path)
        return Frame(x, fields, self.case.case.dim)


class Frame:
    """Particles of one VTU frame, with the attributes the probes read (``x``, ``kind``,
    ``pressure``, ``n_fluid``): fluid particles come first in a frame as in a run."""

    def __init__(self, x3: np.ndarray, fields: dict[str, np.ndarray], d: int):
        self.kind = np.asarray(fields["kind"]).astype(np.int8)
        self.pressure = np.asarray(fields["pressure"], dtype=np.float64)
        self.x = np.ascontiguousarray(x3[:, :d], dtype=np.float64)
        self.n_fluid = len(self.x)
