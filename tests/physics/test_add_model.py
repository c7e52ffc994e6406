"""Adding a model the way docs/architecture.md says ("Where each model lives, and how to add one"):
a toy pressure law with one parameter of its own, written into a copy of the source tree. The
test counts the files the recipe touched (one: ``physics/pressure.py``, for every step from the
case file to the compiled law) and checks, in a process that runs the copy, that the law is a
case key of its own (its key refused under another model, another model's key refused under it),
that its derived constant reaches ``StepParams`` by name, and that the compiled law is the new
branch.
"""

from __future__ import annotations

import filecmp
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import emps

SRC = Path(emps.__file__).parent

#: the recipe for a pressure model: (anchor in physics/pressure.py, text put after it)
FIELD = ("    pressure_smoothing: float = 0.0  #: alpha of ``pressure.smoothing``\n",
         "    pressure_gamma: float = 0.0  #: tait: the exponent\n")
CLASS = ('''        return {**super().describe(), "delta": self.delta, "reference_pressure_Pa": self.p0,
                "zero_pressure_ratio": self.n_fs / self.n0}
''', '''

@PRESSURE_MODELS.register
class TaitPressure(PressureModel):
    """A toy law: P = B ((n/n0)^gamma - 1), B = rho c^2 / gamma (so that K = rho c^2)."""

    name = "tait"
    code = 2

    class Config(PressureConfig):
        model: Literal["tait"] = "tait"
        gamma: Annotated[float, Field(ge=1, le=10)] = 7.0  #: the exponent

    def params(self):
        return self._params(self.rho * self.c**2 / self.cfg.gamma, 0.0, 0.0)._replace(
            pressure_gamma=float(self.cfg.gamma))

    @property
    def bulk_modulus(self):
        return self.rho * self.c**2
''')
BRANCH = ("        p = prm.pressure_scale * (n / n0 - 1.0)\n",
          "    elif code == 2:\n        p = prm.pressure_scale * ((n / n0) ** prm.pressure_gamma - 1.0)\n")

CHECK = textwrap.dedent('''
    import numpy as np
    import emps
    from emps.case.params import RunParameters
    from emps.case.schema import CaseError, load_case
    from emps.stepper.params import StepParams

    assert emps.__file__.startswith(sys.argv[1]), emps.__file__
    case = load_case("hydrostatic", {"pressure.model": "tait", "pressure.gamma": 3.0})
    run = RunParameters.from_case(case, 3)
    prm = run.pressure.params()
    assert prm.pressure_gamma == 3.0 and "pressure_gamma" in StepParams._fields
    n0 = run.n0
    n = np.array([1.0, 1.01, 1.05]) * n0
    B = run.density * run.sound_speed**2 / 3.0
    np.testing.assert_allclose(run.pressure.evaluate(n), B * ((n / n0) ** 3.0 - 1.0), rtol=1e-12, atol=1e-9)
    for over, key in (({"pressure.model": "tait", "pressure.delta": 0.3}, "pressure.delta"),
                      ({"pressure.model": "hyperbolic", "pressure.gamma": 3.0}, "pressure.gamma")):
        try:
            load_case("hydrostatic", over)
        except CaseError as e:
            assert f"key '{key}'" in str(e), str(e)
        else:
            raise AssertionError(f"{key} was accepted")
    try:
        load_case("hydrostatic", {"pressure.model": "toy"})
    except CaseError as e:
        assert "choose one of linear, hyperbolic, tait" in str(e), str(e)
    print("ok")
''')


def _changed(a: Path, b: Path) -> list[str]:
    """The files of tree ``a`` that differ in tree ``b`` or are new there (relative paths)."""
    out = []
    for p in sorted(b.rglob("*.py")):
        rel = p.relative_to(b)
        q = a / rel
        if not q.exists() or not filecmp.cmp(p, q, shallow=False):
            out.append(str(rel))
    return out


def test_a_toy_pressure_model_is_one_file(tmp_path):
    copy = tmp_path / "src" / "emps"
    shutil.copytree(SRC, copy, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    f = copy / "physics" / "pressure.py"
    text = f.read_text()
    for anchor, add in (FIELD, CLASS, BRANCH):
        assert text.count(anchor) == 1, anchor
        text = text.replace(anchor, anchor + add)
    f.write_text(text)
    assert _changed(SRC, copy) == ["physics/pressure.py"]
    r = subprocess.run([sys.executable, "-c", "import sys\n" + CHECK, str(copy)], capture_output=True, text=True,
                       env={"PYTHONPATH": str(copy.parent), "PATH": "/usr/bin:/bin", "NUMBA_CACHE_DIR": str(tmp_path)},
                       timeout=600)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stdout + r.stderr
