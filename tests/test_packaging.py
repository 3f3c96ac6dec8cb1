"""What ``pip install .`` puts in the wheel: every package of the source tree and its data.

``pyproject.toml`` lists the packages by name (the source tree keeps ``blocks``, ``fmus`` and
``analysis`` beside ``hrisim/``, installed as ``hrisim.blocks`` and so on); a package left
out of the list is missing from a wheel, while an editable install still finds it.
"""

from __future__ import annotations

import fnmatch
import subprocess
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SETUPTOOLS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _source(package: str) -> Path:
    """The folder of ``package`` in the source tree, by the ``package-dir`` mapping."""
    parts = package.split(".")
    for k in range(len(parts), 0, -1):
        mapped = SETUPTOOLS["package-dir"].get(".".join(parts[:k]))
        if mapped is not None:
            return ROOT / mapped / Path(*parts[k:])
    raise AssertionError(f"{package} is under no package-dir of pyproject.toml")


def _tracked(folder: Path) -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-z", str(folder)], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    return [ROOT / name for name in out.split("\0") if name]


def test_every_package_of_the_source_tree_is_listed():
    roots = {name: ROOT / folder for name, folder in SETUPTOOLS["package-dir"].items()}
    found = set()
    for name, folder in roots.items():
        for init in folder.rglob("__init__.py"):
            if "__pycache__" in init.parts:
                continue
            package = ".".join([name, *init.parent.relative_to(folder).parts])
            if _source(package) == init.parent:  # not a folder mapped to another name
                found.add(package)
    assert found, "no package found under package-dir"
    missing = sorted(found - set(SETUPTOOLS["packages"]))
    assert not missing, f"add {missing} to [tool.setuptools] packages in pyproject.toml"


def test_every_file_that_is_not_python_is_package_data():
    """A tracked data file inside a package (URDF, C source, schema) is matched by a
    package-data pattern of the package it lies in, or of a package above it."""
    patterns = SETUPTOOLS["package-data"]
    unmatched = []
    for package in SETUPTOOLS["packages"]:
        folder = _source(package)
        for path in _tracked(folder):
            if path.suffix == ".py" or (path.parent != folder and
                                         (path.parent / "__init__.py").exists()):
                continue  # Python, or a file of a subpackage (checked with that one)
            owners = [p for p in SETUPTOOLS["packages"] if _source(p) in path.parents]
            rel = {p: path.relative_to(_source(p)).as_posix() for p in owners}
            if not any(fnmatch.fnmatch(rel[p], pattern) for p in owners
                       for pattern in patterns.get(p, [])):
                unmatched.append(path.relative_to(ROOT).as_posix())
    assert not unmatched, f"add these to [tool.setuptools.package-data]: {unmatched}"
