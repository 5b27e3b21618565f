"""The package ships every sub-package and the templates."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_in_pyproject():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for top in ("wrapper", "reference")
        for p in (ROOT / top).rglob("__init__.py")
    }
    assert found | {"wrapper.templates"} == listed


def test_shipped_studies_are_package_data():
    from wrapper.campaign.study import shipped_studies

    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert "studies/*.toml" in data["wrapper.campaign"]
    assert len(shipped_studies()) >= 5


def test_templates_are_found():
    from wrapper.deck.render import TEMPLATE, _template_dir

    assert (_template_dir() / TEMPLATE).is_file()
