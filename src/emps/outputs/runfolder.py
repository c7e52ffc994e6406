"""The run folder, in one place: the names of the files a run writes, what makes a folder a run
folder, its summary, clearing an old run, and the lock a running run holds (README, "The run
folder" and "Outputs").

Every module that writes or reads a run folder takes the names from here (``SUMMARY``,
``PROBES``, ...); the run loop (``emps.runtime.loop``) writes the summary's contents.
"""

from __future__ import annotations

import json
from pathlib import Path

SUMMARY = "summary.json"  #: the run's status, figures and resolved case
PROBES = "probes.csv"  #: the probes, one row per probe time
FORCES = "forces.csv"  #: forces and moments on wall parts (``output.forces``)
RUN_LOG = "run.log"  #: one line per event
PARTICLES_OUT = "particles_out.csv"  #: the fluid particles that left the domain
PVD = "particles.pvd"  #: the VTU frames' index for ParaView
VTU = "vtu"  #: folder of the VTU frames
SNAPSHOTS = "snapshots"  #: folder of the PNG pictures
CHECKPOINTS = "checkpoints"  #: folder of the checkpoints
LOCK = "run.lock"  #: held while a run writes the folder: its pid
ANIMATIONS = ("animation.mp4", "animation.gif")  #: the animation (mp4, or gif without ffmpeg)
VALIDATION = "validation.json"  #: ``emps validate``'s metrics
REPORT = "report.md"  #: ``emps validate``'s report
PLOTS = "plots"  #: folder of ``emps validate``'s plots


#: files whose presence makes a folder a run folder (summary.json also holds the run's status)
RUN_MARKERS = (SUMMARY, PROBES, RUN_LOG)
#: what a run (and emps validate) writes: removed when a fresh run replaces an old one (only these)
RUN_FILES = (SUMMARY, PROBES, FORCES, RUN_LOG, PARTICLES_OUT, PVD, VALIDATION, REPORT, *ANIMATIONS,
             f"{VTU}/particles_*.vtu", f"{SNAPSHOTS}/snapshot_*.png", f"{CHECKPOINTS}/step_*.npz",
             f"{CHECKPOINTS}/.step_*.tmp", f"{CHECKPOINTS}/damaged_step_*.npz", f"{PLOTS}/*.png")


def run_folder_contents(folder: Path) -> list[str]:
    """What makes ``folder`` a run folder (empty when it is not one): the marker files, and
    ``checkpoints`` when it holds a checkpoint."""
    folder = Path(folder)
    found = [f for f in RUN_MARKERS if (folder / f).is_file()]
    ck = folder / CHECKPOINTS
    if ck.is_dir() and any(ck.glob("step_*.npz")):
        found.append("checkpoints/")
    return found


def read_summary(folder: Path) -> dict | None:
    """``folder/summary.json`` (None when there is none, or it cannot be read, or holds no table)."""
    try:
        s = json.loads((Path(folder) / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return s if isinstance(s, dict) else None


def read_status(folder: Path) -> tuple[str | None, dict]:
    """The status in ``folder/summary.json`` (None when there is none or it cannot be read) and the summary."""
    s = read_summary(folder)
    return (s.get("status") if s is not None else None), (s if s is not None else {})


def describe_folder(folder: Path) -> str:
    """A few words on what a run folder holds, e.g. "a completed run" or "a run (probes.csv, run.log)"."""
    status, s = read_status(folder)
    if status == "running":
        pid = f" (pid {s['pid']})" if s.get("pid") is not None else ""
        return f"a run that is running or was killed{pid}"
    if status is not None:
        return f"a{'n' if status[0] in 'aeiou' else ''} {status} run"
    return f"a run ({', '.join(run_folder_contents(folder))})"


def clear_run_folder(folder: Path) -> None:
    """Remove what an earlier run wrote in ``folder`` (before a fresh run replaces it): the files
    of ``RUN_FILES`` only, and their subfolders when that leaves them empty."""
    folder = Path(folder)
    for pattern in RUN_FILES:
        for f in folder.glob(pattern):
            f.unlink()
    for d in {Path(pattern).parent for pattern in RUN_FILES} - {Path(".")}:
        try:
            (folder / d).rmdir()
        except OSError:
            pass


def _pid_alive(pid: int) -> bool:
    import os

    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


_HELD: set[str] = set()  #: folders whose lock this process holds


class FolderLock:
    """``DIR/run.lock`` while a run writes ``DIR``: it holds the pid of the process. A lock whose
    pid is no longer running (a killed run) is taken over; a live one raises CaseError naming it."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / LOCK
        self.held = False

    def holder(self) -> int | None:
        try:
            return int(self.path.read_text().split()[0])
        except (OSError, ValueError, IndexError):
            return None

    def acquire(self) -> FolderLock:
        import os

        from emps.errors import CaseError

        key = str(self.folder.resolve())
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                pid = self.holder()
                mine = pid == os.getpid() and key not in _HELD  # left by an earlier run of this process
                if pid is not None and _pid_alive(pid) and not mine:
                    raise CaseError(f"'{self.folder}' is in use by another emps run (pid {pid}; lock file "
                                    f"{self.path}); wait for it to end or use another --out") from None
                try:  # a stale lock (its process is gone, or half written): take it over
                    self.path.unlink()
                except FileNotFoundError:
                    pass
                continue
            except OSError as e:
                raise CaseError(f"'{self.folder}': cannot write the lock file {self.path}: {e.strerror or e}") from None
            with os.fdopen(fd, "w") as f:
                f.write(f"{os.getpid()}\n")
            self.held = True
            _HELD.add(key)
            return self
        raise CaseError(f"'{self.folder}': cannot take the lock file {self.path} (another run keeps taking it)")

    def release(self) -> None:
        import os

        if not self.held:
            return
        self.held = False
        _HELD.discard(str(self.folder.resolve()))
        if self.holder() == os.getpid():
            try:
                self.path.unlink()
            except OSError:
                pass


def refuse_existing(folder: Path, hint: str = "") -> None:
    """CaseError (one line naming the folder and ``--overwrite``) when ``folder`` holds a run."""
    from emps.errors import CaseError

    folder = Path(folder)
    if run_folder_contents(folder):
        raise CaseError(f"'{folder}' already holds {describe_folder(folder)}; {hint}add --overwrite to replace it "
                        "(or choose another --out)")
