"""The code style of the repository: ``ruff check`` (the rules of pyproject.toml, ``[tool.ruff]``)
passes over src/, tests/ and benchmarks/."""

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_check_passes():
    ruff = pytest.importorskip("ruff.__main__", reason="ruff is not installed (pip install -e \".[test]\")")
    r = subprocess.run([ruff.find_ruff_bin(), "check", "--no-cache", "src", "tests", "benchmarks"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
