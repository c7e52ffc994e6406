"""The longest positional argument lists in a source tree, and its line count.

    python benchmarks/arg_lists.py [SRC_DIR] [--top N]      (default: src/emps, 12)

Counts each function's positional parameters (``self`` / ``cls`` left out) over every .py file,
prints how many take 15 or more and 10 or more, the ``--top`` longest, and the tree's lines.
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src", nargs="?", default=str(Path(__file__).resolve().parents[1] / "src" / "emps"))
    ap.add_argument("--top", type=int, default=12)
    a = ap.parse_args(argv)
    root = Path(a.src)
    files = [p for p in root.rglob("*.py") if "__pycache__" not in p.parts]
    rows = []
    for p in files:
        for n in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
                k = len(n.args.posonlyargs) + len(n.args.args)
                if n.args.args and n.args.args[0].arg in ("self", "cls"):
                    k -= 1
                rows.append((k, f"{p.relative_to(root)}:{n.lineno} {n.name}"))
    rows.sort(reverse=True)
    print(f"functions with >= 15 positional arguments: {sum(k >= 15 for k, _ in rows)}; "
          f">= 10: {sum(k >= 10 for k, _ in rows)}")
    for k, where in rows[: a.top]:
        print(f"{k:3d}  {where}")
    print(f"lines: {sum(len(p.read_text(encoding='utf-8').splitlines()) for p in files)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
