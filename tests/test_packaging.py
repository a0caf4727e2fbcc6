"""What ``pip install`` puts into site-packages: the litevla package and nothing generic."""

import tomllib
from pathlib import Path

from setuptools import find_packages

ROOT = Path(__file__).resolve().parents[1]


def test_only_litevla_is_installed_and_roadmap_stays_in_the_checkout():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    find = pyproject["tool"]["setuptools"]["packages"]["find"]
    packages = find_packages(ROOT, include=find["include"])
    assert "litevla.runtime" in packages
    assert {name.split(".")[0] for name in packages} == {"litevla"}
    assert (ROOT / "roadmap" / "__init__.py").exists()
