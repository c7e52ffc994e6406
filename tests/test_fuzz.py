"""Fuzzing (hypothesis): case files and ``--set`` values, valid and invalid. Every input either runs
(for a few steps) or is refused with exit 2 and one line; a run that goes unstable stops with its
message and exit 1. Never a traceback, a hang or a crash.

Bounded in time: tiny geometries, ``time.max_steps = 3`` appended to every command (it overrides
any fuzzed value), no PNG pictures nor animation, and a memory limit of 30 MB (``EMPS_MAX_MEMORY``)
so that a fuzzed resolution that would need millions of particles is refused before anything is allocated.
"""

import contextlib
import io
import json
import math
import os
import tempfile
import typing
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from emps.case.schema import Case, load_case, resolved
from emps.cli import main

BOUND = ["--set", "time.max_steps=3", "--set", "output.snapshots=false", "--set", "output.animation=false"]
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow],
                derandomize=True)  # the same examples on every run: the default suite stays reproducible


@pytest.fixture(scope="module", autouse=True)
def memory_limit():
    old = os.environ.get("EMPS_MAX_MEMORY")
    os.environ["EMPS_MAX_MEMORY"] = "30M"
    yield
    if old is None:
        del os.environ["EMPS_MAX_MEMORY"]
    else:
        os.environ["EMPS_MAX_MEMORY"] = old


def _keys(model: type[BaseModel], prefix: str = "") -> list[str]:
    out = []
    for name, f in model.model_fields.items():
        key = prefix + name
        sub = [a for a in typing.get_args(f.annotation) or [f.annotation]
               if isinstance(a, type) and issubclass(a, BaseModel)]
        if sub:
            out += _keys(sub[0], key + ".")
        else:
            out.append(key)
    return out


#: every key of the schema, plus list entries and some that do not exist
KEYS = [k for k in _keys(Case) if k not in ("geometry.fluid", "probes")] + [
    "geometry.fluid.0.min", "geometry.fluid.0.max", "geometry.fluid.1.min", "probes.0.point", "probes.0.kind",
    "probes.1.name", "probes.5.point", "time", "fluid", "nosuch.key", "time.endd", "case..name", ".", "a.0.b"]

scalars = st.one_of(
    st.booleans(), st.integers(-10**20, 10**20), st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-2.0, 2.0), st.floats(1e-4, 0.2), st.sampled_from([0, 1, 2, 3, -1, 0.0, 1e-300, 1e300, 0.5]),
    st.text(max_size=12), st.sampled_from(["linear", "hyperbolic", "sum", "min", "cmps", "standard",
                                           "higher-order", "particles", "front", "pressure"]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=5), inner, max_size=3)),
                      max_leaves=8)


NAMES = ["linear", "hyperbolic", "sum", "min", "cmps", "standard", "higher-order", "particles", "front", "pressure"]


def near(v):
    """Values near a valid one, of its type: mostly valid, some just outside the allowed range."""
    if isinstance(v, bool):
        return st.booleans()
    if isinstance(v, int):
        return st.integers(max(-1, v // 2 - 1), 2 * v + 3)
    if isinstance(v, float):
        return st.floats(0.3, 2.0).map(lambda f: v * f) if v != 0 else st.floats(-1.0, 1.0)
    if isinstance(v, str):
        return st.sampled_from([v] + NAMES)
    if isinstance(v, list) and v:
        return st.tuples(*[near(x) for x in v]).map(list)
    return values


def defaults_of(data: dict) -> dict[str, object]:
    """Dotted key -> value of a resolved case (list entries by index)."""
    out = {}

    def walk(node, prefix):
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, f"{prefix}{k}.")
        elif isinstance(node, list) and node and isinstance(node[0], dict):
            for k, v in enumerate(node):
                walk(v, f"{prefix}{k}.")
        elif node is not None:
            out[prefix[:-1]] = node

    walk(data, "")
    return out


def edit(base: dict, anything: bool):
    """(key, value) pairs. Near-valid: a key of the case with a value near its valid one (mostly
    valid, some out of range). Anything: also wrong keys and values of any type."""
    known = defaults_of(base)
    if not anything:
        return st.sampled_from(sorted(known)).flatmap(lambda k: st.tuples(st.just(k), near(known[k])))
    keys = sorted(known) + [k for k in KEYS if k not in known]
    return st.sampled_from(keys).flatmap(
        lambda k: st.tuples(st.just(k), st.one_of(near(known[k]), values) if k in known else values))


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


def toml_dump(data: dict) -> str:
    top = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    sections = [f"[{json.dumps(k)}]\n" + "".join(f"{json.dumps(kk)} = {toml_value(vv)}\n" for kk, vv in v.items())
                for k, v in data.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n" + "\n".join(sections)


def base_case(dim: int) -> dict:
    if dim == 2:
        geo = {"tank": [0.3, 0.2], "fluid": [{"min": [0.0, 0.0], "max": [0.1, 0.1]}]}
        g, point = [0.0, -9.8], [0.05, 0.0]
    else:
        geo = {"tank": [0.25, 0.1, 0.2], "fluid": [{"min": [0.0, 0.0, 0.0], "max": [0.1, 0.1, 0.1]}]}
        g, point = [0.0, 0.0, -9.8], [0.05, 0.05, 0.0]
    return {"case": {"name": "fuzz", "dim": dim}, "time": {"end": 0.01}, "fluid": {"gravity": g},
            "resolution": {"l0": 0.05}, "geometry": geo,
            "probes": [{"name": "p", "kind": "pressure", "point": point}, {"name": "front", "kind": "front"}],
            "output": {"probe_interval": 0.002, "vtu_interval": 0.004}}


def set_key(data: dict, key: str, value) -> None:
    node = data
    parts = key.split(".")
    for part in parts[:-1]:
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                return
            node = node[int(part)]
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            return
    if isinstance(node, dict):
        node[parts[-1]] = value
    elif isinstance(node, list) and parts[-1].isdigit() and int(parts[-1]) < len(node):
        node[int(parts[-1])] = value


def run_cli(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as e:  # argparse
            code = e.code
    return code, err.getvalue()


def check_outcome(code: int, err: str) -> None:
    assert "Traceback" not in err
    assert code in (0, 1, 2), (code, err)
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and err.startswith("emps: error: "), err
    elif code == 1:
        assert err.startswith("emps: run unstable: ") or err.startswith("emps: run failed: "), err
    else:
        assert err == "", err


def run_case_text(text: str, extra: list[str] = ()) -> tuple[int, str]:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "case.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        return run_cli(["run", str(path), "--quiet", "--out", str(Path(d) / "out"), *extra, *BOUND])


BASES = {d: resolved(load_case(base_case(d))) for d in (2, 3)}


def fuzz_case(anything):
    return st.sampled_from([2, 3]).flatmap(
        lambda d: st.tuples(st.just(d), st.lists(edit(BASES[d], anything), max_size=3)))


def run_edited_case(case, drop=()):
    dim, edits = case
    data = base_case(dim)
    for k in drop:
        data.pop(k, None)
    for key, value in edits:
        set_key(data, key, value)
    check_outcome(*run_case_text(toml_dump(data)))


@FUZZ
@given(case=fuzz_case(anything=False))
def test_fuzzed_case_files_near_valid(case):
    run_edited_case(case)


@FUZZ
@given(case=fuzz_case(anything=True),
       drop=st.lists(st.sampled_from(["time", "fluid", "geometry", "probes", "output", "case", "resolution"]),
                     max_size=2))
def test_fuzzed_case_files_anything(case, drop):
    run_edited_case(case, drop)


#: lines of case files, valid and not, that the text fuzz strings together
LINES = ["[time]", "end = 1", "[geometry]", "tank = [0.3, 0.2]", "[[geometry.fluid]]", "min = [0, 0]",
         "max = [0.1, 0.1]", "[[probes]]", "name = 'p'", "kind = 'front'", "l0 = 0.05", "[resolution]", "= =", "[",
         "\x00", 'a = "\\u00e9"', "dim = 3", "[case]"]


@FUZZ
@given(text=st.one_of(st.text(max_size=200), st.lists(st.sampled_from(LINES), max_size=12).map("\n".join)))
def test_fuzzed_case_file_text(text):
    check_outcome(*run_case_text(text, ["--set", "resolution.l0=0.05"]))


DAMBREAK = ["--set", "resolution.l0=0.048", "--set", "time.end=0.01", "--set", "output.vtu_interval=0.004"]
DAMBREAK_BASE = resolved(load_case("dambreak", [a for a in DAMBREAK if a != "--set"]))


def run_dambreak_with(sets, raw=()):
    with tempfile.TemporaryDirectory() as d:
        argv = ["run", "dambreak", "--quiet", "--out", str(Path(d) / "out"), *DAMBREAK]
        for k, v in sets:
            argv += ["--set", f"{k}={v}"]
        for r in raw:
            argv += ["--set", r]
        check_outcome(*run_cli(argv + BOUND))


@FUZZ
@given(sets=st.lists(edit(DAMBREAK_BASE, anything=False).map(lambda kv: (kv[0], toml_value(kv[1]))), max_size=3))
def test_fuzzed_set_values_near_valid(sets):
    run_dambreak_with(sets)


@FUZZ
@given(sets=st.lists(st.one_of(edit(DAMBREAK_BASE, anything=True).map(lambda kv: (kv[0], toml_value(kv[1]))),
                               st.tuples(st.sampled_from(KEYS), st.text(max_size=15))), max_size=3),
       raw=st.lists(st.text(max_size=20), max_size=1))
def test_fuzzed_set_values_anything(sets, raw):
    run_dambreak_with(sets, raw)


def test_the_fuzz_harness_sees_all_three_outcomes():
    # the harness itself: a valid tiny case runs, a bad value is refused, a blow-up is reported
    assert run_case_text(toml_dump(base_case(2)))[0] == 0
    assert run_case_text(toml_dump(base_case(3)))[0] == 0
    code, err = run_case_text(toml_dump(base_case(2)), ["--set", "resolution.l0=nan"])
    assert code == 2 and "resolution.l0" in err
    code, err = run_case_text(toml_dump(base_case(2)), ["--set", "resolution.l0=1e-4"])
    assert code == 2 and "memory" in err
    code, err = run_case_text(toml_dump(base_case(2)), ["--set", "stability.max_velocity=1e-9"])
    assert code == 1 and "unstable" in err


STRICT = [  # (--set, key): a value of the wrong type is refused, not converted (issue 17, item 7)
    ('resolution.l0="0.01"', "resolution.l0"),
    ("time.end=true", "time.end"),
    ("output.vtu=1", "output.vtu"),
    ('output.snapshots="false"', "output.snapshots"),
    ("neighbours.interval=12.0", "neighbours.interval"),
    ("time.max_steps=true", "time.max_steps"),
    ('geometry.tank=["0.864", 0.48]', "geometry.tank.0"),
    ("fluid.gravity=[0, false]", "fluid.gravity.1"),
]


@pytest.mark.parametrize("setting,key", STRICT)
def test_strict_types_exit_2_naming_the_key(setting, key):
    code, err = run_cli(["run", "dambreak", "--quiet", "--out", "/nonexistent/never", "--set", setting])
    check_outcome(code, err)
    assert code == 2 and f"key '{key}'" in err and "must be" in err, err


def test_strict_types_keep_integers_for_floats_and_python_containers():
    # an integer where a float is expected is a number (TOML writes 1 for 1.0); tuples and numpy
    # scalars from the Python API are taken as lists and numbers
    import numpy as np

    c = load_case("dambreak", {"time.end": 1, "geometry.tank": (np.float64(0.9), 1),
                               "neighbours.interval": np.int64(6)})
    assert c.time.end == 1.0 and c.geometry.tank == [0.9, 1.0] and c.neighbours.interval == 6


@pytest.mark.parametrize("l0", ["1e-300", "1e-30", "1e-15"])
def test_absurdly_small_l0_says_so_without_nan(l0):
    code, err = run_cli(["run", "dambreak", "--quiet", "--out", "/nonexistent/never", "--set", f"resolution.l0={l0}"])
    check_outcome(code, err)
    assert code == 2 and "resolution.l0" in err and "astronomically" in err and "nan" not in err.lower(), err
