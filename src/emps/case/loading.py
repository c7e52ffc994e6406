"""Loading a case: TOML (a built-in name or a path) or a dict, ``--set`` overrides, validation
into a frozen ``Case`` (``emps.case.sections``), and the one-line messages of its errors.

``--set a.b=VALUE`` overrides any key by its dotted name; VALUE is read as a TOML value, and a bare
word as a string. An override that changes a family's model (``--set collision.model=fixed`` on a
case file with a ``dynamic`` collision) replaces the section's model: the case file's keys of
that section that the new model does not take are left out (keys given by ``--set`` are always
checked). Errors are raised as ``CaseError`` with one line that names the key and what is wrong.
"""

from __future__ import annotations

import copy
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from emps.case.checks import BadKey
from emps.case.sections import FAMILIES, Case
from emps.errors import CaseError

#: one-line messages of the strict type checks (pydantic's say "Input should be ...")
_STRICT = {"float_type": "must be a number, not a string or a boolean",
           "int_type": "must be an integer, not a string, a boolean or a decimal number",
           "bool_type": "must be true or false, not a number or a string",
           "string_type": "must be a string (in quotes)",
           "list_type": "must be a list [...]"}


def _plain(v: Any) -> Any:
    """Python-API input made TOML-like for the strict schema: tuples become lists, numpy scalars
    plain numbers (so that ``overrides={"geometry.tank": (1.0, 0.5)}`` still works)."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if type(v).__module__ == "numpy" and hasattr(v, "item"):
        if getattr(v, "ndim", 0):
            return _plain(v.tolist())
        return v.item()
    return v


def _family_error(e: dict) -> str | None:
    """The message of an error in a model family's section (``sections.family_section``), whose
    location holds the model's name after the section's (removed here); None for other errors."""
    loc = e["loc"]
    family = FAMILIES.get(loc[0]) if loc and isinstance(loc[0], str) else None
    if family is None:
        return None
    if e["type"] == "union_tag_invalid":
        tag = (e.get("ctx") or {}).get("tag")
        return (f"key '{loc[0]}.model': unknown {family.what} model {tag!r}; choose one of "
                f"{', '.join(family)}")
    if e["type"] in ("union_tag_not_found", "model_attributes_type", "dict_type") and len(loc) == 1:
        return f"key '{loc[0]}': must be a section (a table of keys)"
    if len(loc) >= 3 and loc[1] in family and e["type"] == "extra_forbidden":
        cls = family[loc[1]]
        key = ".".join(str(p) for p in loc[2:])
        renamed = getattr(cls.Config, "renamed", {}).get(key)
        hint = (f"; its {renamed} is key '{loc[0]}.{renamed}'" if renamed else "")
        keys = ", ".join(k for k in cls.Config.model_fields if k != "model") or "model only"
        return f"key '{loc[0]}.{key}': {loc[0]}.model = \"{loc[1]}\" does not take {key} (its keys: {keys}){hint}"
    if len(loc) >= 2 and loc[1] in family:
        e["loc"] = (loc[0], *loc[2:])
    return None


def _format_validation(err: ValidationError) -> str:
    e = err.errors()[0]
    ctx = e.get("ctx") or {}
    exc = ctx.get("error")
    if isinstance(exc, BadKey):
        return f"key '{exc.key}': {exc.msg}"
    fam = _family_error(e)
    if fam is not None:
        return fam
    loc = ".".join(str(p) for p in e["loc"])
    msg = e["msg"]
    if e["type"] == "extra_forbidden":
        msg = "unknown key"
    elif msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if e["type"] == "missing":
        msg = "required key is missing"
    msg = _STRICT.get(e["type"], msg)
    shown = e["type"] not in ("missing", "extra_forbidden") and not isinstance(e.get("input"), dict | list)
    return f"key '{loc}': {msg}" + (f" (got {e['input']!r})" if shown else "")


def builtin_cases() -> dict[str, Path]:
    root = resources.files("emps") / "cases"
    return {p.name[:-5]: Path(str(p)) for p in root.iterdir() if p.name.endswith(".toml")}


def case_file(case: str | Path) -> Path:
    """The file of a built-in case name or a path."""
    cases = builtin_cases()
    if isinstance(case, str) and case in cases:
        return cases[case]
    path = Path(case)
    if not path.exists():
        raise CaseError(f"case '{case}': no such built-in case or file (built-in: {', '.join(sorted(cases))})")
    return path


def resolve_files(data: dict, base: Path) -> None:
    """Make the ``file`` keys of ``geometry.walls``, ``geometry.fluid`` and ``motion`` absolute: a relative one is
    relative to ``base``, the case file's folder (the current folder for a dict)."""
    geo = data.get("geometry")
    geo = geo if isinstance(geo, dict) else {}
    lists = [geo.get(section) for section in ("walls", "fluid")] + [data.get("motion")]
    for entries in lists:
        for entry in entries if isinstance(entries, list) else []:
            if isinstance(entry, dict) and isinstance(entry.get("file"), str) and entry["file"]:
                entry["file"] = str((base / Path(entry["file"]).expanduser()).absolute())


def read_case_dict(case: str | Path) -> tuple[dict, str]:
    """Raw TOML dict of a built-in case name or a path, and the name it is known by."""
    path = case_file(case)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise CaseError(f"case file '{path}': not valid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise CaseError(f"case file '{path}': cannot be read: {e}") from None
    name = data.get("case", {}).get("name") if isinstance(data.get("case"), dict) else None
    return data, name or path.stem


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value, or a bare word read as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(data: dict, key: str, value: Any) -> None:
    """Set ``data[a][b]... = value`` for the dotted ``key`` (integer parts index lists)."""
    parts = key.split(".")
    if not key or any(p == "" for p in parts):
        raise CaseError(f"key '{key}': not a valid dotted key")
    node: Any = data
    for k, part in enumerate(parts[:-1]):
        here = ".".join(parts[: k + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise CaseError(f"key '{here}': no such list entry")
            node = node[int(part)]
        else:
            if part not in node:
                node[part] = {}
            elif not isinstance(node[part], dict | list):
                raise CaseError(f"key '{here}': is a value, not a section")
            node = node[part]
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise CaseError(f"key '{key}': no such list entry")
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise CaseError(f"key '{key}': is a value, not a section")


def load_case(case: str | Path | dict, overrides: dict[str, Any] | list[str] | None = None) -> Case:
    """Load and validate a case: a built-in name, a path to a TOML file, or a dict.

    ``overrides`` is a dict ``{"time.end": 0.5}`` or a list of ``"key=VALUE"`` strings."""
    if isinstance(case, dict):
        data, name = copy.deepcopy(case), case.get("case", {}).get("name", "case")
        base = Path.cwd()
    else:
        data, name = read_case_dict(case)
        base = case_file(case).parent
    items: list[tuple[str, Any]] = []
    for o in overrides or []:
        if isinstance(overrides, dict):
            items.append((o, overrides[o]))
        else:
            if "=" not in o:
                raise CaseError(f"--set '{o}': expected KEY=VALUE")
            k, v = o.split("=", 1)
            items.append((k.strip(), parse_value(v.strip())))
    before = {sec: data.get(sec, {}).get("model") if isinstance(data.get(sec), dict) else None for sec in FAMILIES}
    for k, v in items:
        apply_override(data, k, _plain(v))
    _drop_other_models_keys(data, before, {k for k, _ in items})
    data = _plain(data)
    resolve_files(data, base)
    data.setdefault("case", {})
    if isinstance(data["case"], dict):
        data["case"].setdefault("name", name)
    try:
        return Case.model_validate(data)
    except ValidationError as e:
        raise CaseError(_format_validation(e)) from None


def _drop_other_models_keys(data: dict, before: dict, overridden: set[str]) -> None:
    """Where an override changed a family's model, leave out the section's keys (not overridden)
    that the new model does not take: they were the case file's keys for its own model."""
    for sec, family in FAMILIES.items():
        node = data.get(sec)
        if f"{sec}.model" not in overridden or not isinstance(node, dict):
            continue
        new = node.get("model")
        if new == before[sec] or new not in family:
            continue
        fields = family[new].Config.model_fields
        for k in [k for k in node if k not in fields and f"{sec}.{k}" not in overridden]:
            del node[k]


def resolved(case: Case) -> dict:
    """The fully resolved case as a plain dict (for summary.json)."""
    return case.model_dump(mode="json")


def upgrade_resolved(params: dict) -> dict:
    """A resolved case (``resolved``) as an older emps wrote it into summary.json and checkpoints,
    made valid for this version's sections: a key renamed since then takes its new name
    (``collision.distance`` of a ``dynamic`` collision is its ``collision.range``), and the keys of
    a family's section that its model does not take are left out (older versions stored every
    model's keys; the run's model did not read them, so the run stays the same)."""
    data = copy.deepcopy(params)
    for sec, family in FAMILIES.items():
        node = data.get(sec)
        if not isinstance(node, dict) or node.get("model", family.default) not in family:
            continue
        config = family[node.get("model", family.default)].Config
        for old, new in getattr(config, "renamed", {}).items():
            if old in node and new not in node:
                node[new] = node.pop(old)
        for k in [k for k in node if k not in config.model_fields]:
            del node[k]
    return data


def load_resolved(params: dict) -> Case:
    """The ``Case`` of a resolved case of this or an older version (``upgrade_resolved``)."""
    return load_case(upgrade_resolved(params))
