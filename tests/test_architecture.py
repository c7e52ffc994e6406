"""The layout's promises (docs/architecture.md): no import cycles, each package imports only those
below it, and the weight of eq 4 is computed in one place."""

import ast
import re
import tokenize
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
#: the layers of docs/architecture.md, bottom first; a package may import its own layer and those below
LAYERS = [
    {"errors", "particles", "cache", "_version"},
    {"physics"},
    {"geometry", "neighbours"},
    {"walls"},
    {"case"},
    {"stepper", "outputs"},
    {"gpu"},
    {"runtime"},
    {"validation"},
    {"bench", "cli", "__init__", "__main__"},
]
LEVEL = {name: k for k, layer in enumerate(LAYERS) for name in layer}


def _modules() -> dict[str, Path]:
    mods = {}
    for f in (SRC / "emps").rglob("*.py"):
        parts = list(f.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = f
    return mods


def _imports(mods: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> emps modules it imports, at module or function level (relative imports resolved)."""

    def known(name):
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name

    graph = {}
    for m, f in mods.items():
        out = set()
        is_pkg = f.name == "__init__.py"
        tree = ast.parse(f.read_text(encoding="utf-8"))
        # imports under ``if TYPE_CHECKING:`` are for annotations only, never run: not edges
        typing_only = {id(n) for t in ast.walk(tree) if isinstance(t, ast.If)
                       and getattr(t.test, "id", getattr(t.test, "attr", None)) == "TYPE_CHECKING"
                       for stmt in t.body for n in ast.walk(stmt)}
        for node in ast.walk(tree):
            if id(node) in typing_only:
                continue
            names = []
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    pkg = m.split(".") if is_pkg else m.split(".")[:-1]
                    base = ".".join(pkg[: len(pkg) - node.level + 1] + ([base] if base else []))
                names = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            out |= {known(n) for n in names if n.startswith("emps")}
        ancestors = {".".join(m.split(".")[:k]) for k in range(1, m.count(".") + 1)}
        graph[m] = out - {m, ""} - ancestors
    return graph


def test_there_are_no_import_cycles():
    graph = _imports(_modules())
    state: dict[str, int] = {}

    def visit(m, path):
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                cycle = path[path.index(n):] + [n]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if n not in state:
                visit(n, path + [n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_no_package_imports_one_above_it():
    mods = _modules()
    assert {_package(m) for m in mods} <= set(LEVEL), "a package is missing from LAYERS (docs/architecture.md)"
    up = [(m, n) for m, deps in _imports(mods).items() for n in deps
          if LEVEL[_package(n)] > LEVEL[_package(m)]]
    assert not up, "imports of a higher layer: " + ", ".join(f"{a} -> {b}" for a, b in up)


def test_no_module_imports_the_package_face():
    """Inside src/emps nothing imports from ``emps`` itself (its ``__init__``: the Python API, at the
    top): ``from emps import X`` of a name that is not a submodule, or a bare ``import emps``. (The
    layer test cannot see it: ``emps`` is every module's ancestor.)"""
    mods = _modules()
    hits = []
    for m, f in mods.items():
        if m == "emps":
            continue
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module == "emps":
                hits += [f"{m}: from emps import {a.name}" for a in node.names if f"emps.{a.name}" not in mods]
            elif isinstance(node, ast.Import):
                hits += [f"{m}: import emps" for a in node.names if a.name == "emps" and a.asname is None]
    assert not hits, "imports of the package face: " + ", ".join(hits)


def _code_lines(f: Path) -> dict[int, str]:
    """Line number -> the line's code without strings and comments."""
    lines: dict[int, str] = {}
    with open(f, "rb") as fh:
        for tok in tokenize.tokenize(fh.readline):
            if tok.type in (tokenize.STRING, tokenize.COMMENT, tokenize.ENCODING):
                continue
            lines[tok.start[0]] = lines.get(tok.start[0], "") + " " + tok.string
    return lines


def test_the_weight_of_eq_4_is_written_once():
    """``re / r - 1`` or ``re * (1/r) - 1`` (whatever its names) appears in one place of src/:
    ``physics.kernel``."""
    pattern = re.compile(r"\b(re\w*|radius)\s*[/*]\s*[^-+*/]+?-\s*1(\.0)?\b")
    hits = [f"{f.relative_to(SRC)}:{k}" for f in sorted((SRC / "emps").rglob("*.py"))
            for k, code in _code_lines(f).items() if pattern.search(code)]
    assert len(hits) == 1 and hits[0].startswith("emps/physics/kernel.py"), hits
