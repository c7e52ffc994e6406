"""A small VTU (VTK XML unstructured grid) writer for particles, and the PVD collection.

Each particle is a VTK_VERTEX cell; point data are written as base64-encoded binary arrays
(``format="binary"``, UInt32 byte-count header), which ParaView reads directly.
"""

from __future__ import annotations

import base64
from pathlib import Path

import numpy as np

from emps.outputs.files import atomic_write
from emps.outputs.runfolder import VTU

_VTK_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.float32): "Float32", np.dtype(np.int32): "Int32",
              np.dtype(np.int64): "Int64", np.dtype(np.int8): "Int8", np.dtype(np.uint8): "UInt8"}


def _data_array(name: str, a: np.ndarray, ncomp: int = 1) -> str:
    a = np.ascontiguousarray(a)
    raw = a.tobytes()
    payload = base64.b64encode(np.uint32(len(raw)).tobytes() + raw).decode("ascii")
    return (f'<DataArray type="{_VTK_TYPES[a.dtype]}" Name="{name}" NumberOfComponents="{ncomp}" '
            f'format="binary">{payload}</DataArray>')


def write_vtu(path: Path, x: np.ndarray, fields: dict[str, np.ndarray]) -> None:
    """Points ``x`` ``[n, d]`` (padded to 3D) and point fields (scalars ``[n]`` or vectors ``[n, d]``)."""
    n, d = x.shape
    pts = np.zeros((n, 3))
    pts[:, :d] = x
    parts = []
    for name, a in fields.items():
        if a.ndim == 2:
            v = np.zeros((n, 3), dtype=a.dtype)
            v[:, : a.shape[1]] = a
            parts.append(_data_array(name, v, 3))
        else:
            parts.append(_data_array(name, a))
    xml = (
        '<?xml version="1.0"?>\n'
        '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt32">\n'
        f'<UnstructuredGrid><Piece NumberOfPoints="{n}" NumberOfCells="{n}">\n'
        f'<PointData>{"".join(parts)}</PointData>\n'
        f'<Points>{_data_array("Points", pts, 3)}</Points>\n'
        f'<Cells>{_data_array("connectivity", np.arange(n, dtype=np.int64))}'
        f'{_data_array("offsets", np.arange(1, n + 1, dtype=np.int64))}'
        f'{_data_array("types", np.ones(n, dtype=np.uint8))}</Cells>\n'
        '</Piece></UnstructuredGrid>\n</VTKFile>\n'
    )
    atomic_write(path, xml)


def read_vtu_points(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read back a file written by ``write_vtu`` (tests and post-processing)."""
    import re
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    out = {}
    types = {v: k for k, v in _VTK_TYPES.items()}
    for da in root.iter("DataArray"):
        raw = base64.b64decode(da.text)
        nbytes = int(np.frombuffer(raw[:4], np.uint32)[0])
        a = np.frombuffer(raw[4 : 4 + nbytes], types[da.get("type")])
        nc = int(da.get("NumberOfComponents", "1"))
        out[da.get("Name")] = a.reshape(-1, nc) if nc > 1 else a
    del re
    return out.pop("Points"), out


class PvdWriter:
    """Keeps ``particles.pvd`` listing every VTU written so far (rewritten atomically each time)."""

    def __init__(self, folder: Path, name: str = "particles"):
        self.folder = Path(folder)
        self.name = name
        self.entries: list[tuple[float, str]] = []
        (self.folder / VTU).mkdir(parents=True, exist_ok=True)

    def write(self, t: float, x: np.ndarray, fields: dict[str, np.ndarray]) -> None:
        fname = f"vtu/{self.name}_{len(self.entries):05d}.vtu"
        write_vtu(self.folder / fname, x, fields)
        self.entries.append((t, fname))
        try:
            self.write_index()
        except BaseException:  # the collection lists only what it had (the VTU stays, unlisted)
            self.entries.pop()
            raise

    def restore(self, times: list[float]) -> None:
        """Continue a collection (a resumed run): entries ``0..len(times)-1`` are kept, later VTU
        files (written after the checkpoint) are removed, and the ``.pvd`` is rewritten."""
        self.entries = [(float(t), f"vtu/{self.name}_{k:05d}.vtu") for k, t in enumerate(times)]
        for f in (self.folder / VTU).glob(f"{self.name}_*.vtu"):
            stem = f.stem[len(self.name) + 1:]
            if not stem.isdigit() or int(stem) >= len(self.entries):
                f.unlink()
        self.write_index()

    def write_index(self) -> None:
        body = "".join(f'<DataSet timestep="{tt:.9g}" part="0" file="{f}"/>\n' for tt, f in self.entries)
        atomic_write(self.folder / f"{self.name}.pvd",
                     '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n<Collection>\n'
                     f'{body}</Collection>\n</VTKFile>\n')
