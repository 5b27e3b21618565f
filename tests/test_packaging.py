"""The package ships every sub-package and the templates."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_folder_is_listed_in_pyproject():
    # Every folder of code or data, listed explicitly: a folder setuptools sees as an
    # importable package but that is not listed makes it warn at every install
    # ("Package ... is absent from the `packages` configuration").
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(folder.relative_to(ROOT).parts)
        for top in ("wrapper", "reference")
        for folder in [ROOT / top, *(ROOT / top).rglob("*")]
        if folder.is_dir() and folder.name != "__pycache__" and any(p.is_file() for p in folder.iterdir())
    }
    assert found | {"wrapper.templates"} == listed


def test_shipped_studies_are_package_data():
    from wrapper.campaign.study import shipped_studies

    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert data["wrapper.campaign.studies"] == ["*.toml"]
    assert len(shipped_studies()) >= 5


def test_templates_are_found():
    from wrapper.deck.render import TEMPLATE, _template_dir

    assert (_template_dir() / TEMPLATE).is_file()
