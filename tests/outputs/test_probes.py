"""Probe input (issue 17, item 6): names are probes.csv columns (unique, not "t", without a comma,
a quote or a control character), points lie in the tank (faces included). Each bad input is
refused with exit 2 and one line naming the key, before anything is written."""

import contextlib
import io

import pytest

import emps
from emps.case.schema import CaseError
from emps.cli import main

BAD = [
    ('probes.0.name="t"', "probes.0.name", "time column"),
    ('probes.0.name="p,B"', "probes.0.name", "comma"),
    ('probes.0.name="p\\"B"', "probes.0.name", "quote"),
    ("probes.0.name=\"p'B\"", "probes.0.name", "quote"),
    ('probes.0.name="p\\nB"', "probes.0.name", "newline"),
    ('probes.0.name=""', "probes.0.name", "1 to 100"),
    ('probes.0.name=" pB"', "probes.0.name", "spaces"),
    ('probes.0.name="p_C"', "probes.2.name", "duplicate"),  # the dam break's probe 2 is p_C
    ("probes.0.name=3", "probes.0.name", "string"),
    ("probes.1.point=[0.9, 0.012]", "probes.1.point", "outside the tank"),  # beyond the right wall (0.864)
    ("probes.1.point=[0.1, -0.01]", "probes.1.point", "outside the tank"),  # under the floor
    ("probes.1.point=[0.1, 0.5]", "probes.1.point", "outside the tank"),  # above the tank (0.48)
]


@pytest.mark.parametrize("setting,key,what", BAD)
def test_bad_probe_is_refused_with_exit_2_naming_the_key(setting, key, what, tmp_path):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(["run", "dambreak", "--quiet", "--out", str(tmp_path / "out"), "--set", setting])
    msg = err.getvalue()
    assert code == 2 and len(msg.strip().splitlines()) == 1, msg
    assert f"key '{key}'" in msg and what in msg, msg
    assert not (tmp_path / "out" / "probes.csv").exists()


def test_level_probe_outside_the_tank_and_points_on_the_faces():
    with pytest.raises(CaseError, match=r"key 'probes\.4\.point'.*outside the tank"):
        emps.load_case("lobovsky", ["probes.4.point=[-0.01]"])  # a level gauge left of the tank
    # on the faces is inside: sensors on the walls and the floor (the built-in cases' p_B, p_C, P1-P4)
    c = emps.load_case("dambreak", ["probes.1.point=[0.0, 0.0]", "probes.2.point=[0.864, 0.48]"])
    assert c.probes[2].point == [0.864, 0.48]
    # names with spaces, dots, units and non-ASCII letters are fine columns
    assert emps.load_case("dambreak", ['probes.0.name="front x (m) é"']).probes[0].name == "front x (m) é"
    from emps.case.schema import builtin_cases

    for name in builtin_cases():  # every built-in case's probes pass the checks
        emps.load_case(name)
