"""The model families' case sections (``emps.case.sections``, ``emps.physics.model``): a key of
another model is refused by name, a section without ``model`` is its family's default model's, a
``--set`` that changes a model leaves the case file's keys of the old model out, and a resolved
case of an older version (every model's keys, the dynamic collision's range as
``collision.distance``) still loads."""

import subprocess
import sys

import pytest

from emps.case.loading import load_case, resolved, upgrade_resolved
from emps.errors import CaseError


def test_a_key_of_another_model_exits_2_with_one_line_naming_it():
    r = subprocess.run([sys.executable, "-m", "emps", "run", "dambreak", "--set", "pressure.model=linear",
                        "--set", "pressure.delta=0.3"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "key 'pressure.delta'" in lines[0] and 'pressure.model = "linear"' in lines[0]


def test_the_shipped_dynamic_collisions_have_their_range():
    for name in ("dambreak", "lobovsky", "koshizuka_oka", "wavemaker"):
        c = load_case(name)
        assert c.collision.model == "dynamic" and c.collision.range == 0.8, name
        assert "distance" not in resolved(c)["collision"]


def test_a_section_without_model_is_the_default_model():
    c = load_case("dambreak", {"collision": {"distance": 0.4}})  # the file's section replaced: fixed
    assert c.collision.model == "fixed" and c.collision.distance == 0.4


def test_a_model_changed_by_set_drops_the_files_keys_of_the_old_model():
    c = load_case("dambreak", ["collision.model=fixed"])  # the file: dynamic, range = 0.8
    assert c.collision.model == "fixed" and c.collision.distance == 0.5
    c = load_case("dambreak", {"pressure.model": "linear"})  # the file: hyperbolic, delta = 0.3
    assert c.pressure.model == "linear" and "delta" not in resolved(c)["pressure"]
    with pytest.raises(CaseError, match="key 'collision.range'"):  # a key given by --set is checked
        load_case("dambreak", {"collision.model": "fixed", "collision.range": 0.8})


def test_a_resolved_case_of_an_older_version_loads_with_the_same_meaning():
    old = resolved(load_case("dambreak"))
    old["collision"] = {"model": "dynamic", "distance": 0.8, "restitution": 0.2, "background": 0.01,
                        "background_min": 0.0}
    old["pressure"] = {"model": "linear", "surface_threshold": 0.97, "delta": 0.3, "reference_pressure": None,
                       "zero_pressure_ratio": 0.99, "smoothing": 0.0}
    old["density"] = {"model": "summation", "diffusion": 0.1}
    with pytest.raises(CaseError):
        load_case(old)
    c = load_case(upgrade_resolved(old))
    assert c.collision.range == 0.8 and c.pressure.model == "linear" and c.density.model == "summation"
