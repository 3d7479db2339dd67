"""One TOML import for every Python the package supports (ftcblocks._toml)."""

from __future__ import annotations

import re
from pathlib import Path

from ftcblocks._toml import tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_tomli_is_a_dependency_where_tomllib_is_missing():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["requires-python"] == ">=3.10"
    assert "tomli>=2; python_version < '3.11'" in meta["dependencies"]


def test_the_package_imports_tomllib_in_one_place():
    importing = [
        p.relative_to(ROOT).as_posix()
        for p in (ROOT / "ftcblocks").rglob("*.py")
        if re.search(r"^\s*(import tomllib|import tomli|from tomllib)", p.read_text(), re.M)
    ]
    assert importing == ["ftcblocks/_toml.py"]
