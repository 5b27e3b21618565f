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


def test_installed_copy_finds_templates_and_plugin_sources(tmp_path):
    # A plain (non-editable) install: the templates and the plugin sources must be found
    # inside the installed package, not beside a checkout (a bug once: every deck failed).
    import subprocess
    import sys

    target = tmp_path / "site"
    out = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--disable-pip-version-check",
                          "--target", str(target), str(ROOT)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import wrapper; "
            "from wrapper.deck.render import _template_dir; from wrapper.run.plugin_build import sources; "
            "assert wrapper.__file__.startswith(sys.argv[1]), wrapper.__file__; "
            "assert str(_template_dir()).startswith(sys.argv[1]) and (_template_dir() / 'compress.lmp.j2').is_file(); "
            "names = {p.name for p in sources()}; assert 'bond_musen_elastic.cpp' in names, names; "
            "assert all(str(p).startswith(sys.argv[1]) for p in sources())")
    check = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, text=True, cwd=tmp_path)
    assert check.returncode == 0, check.stderr[-2000:]
    assert (target / "wrapper" / "run" / "plugin" / "README.md").is_file()
