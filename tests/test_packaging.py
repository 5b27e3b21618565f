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
    from wrapper.run.lammps.deck import TEMPLATE
    from wrapper.run.templating import _template_dir

    assert (_template_dir() / TEMPLATE).is_file()


def test_installed_copy_finds_templates_and_plugin_sources(tmp_path):
    # A plain (non-editable) install: the templates and the plugin sources must be found
    # inside the installed package, not beside a checkout (a bug once: every deck failed).
    import subprocess
    import sys

    import shutil

    source = tmp_path / "source"  # a copy: the build leaves build/ and *.egg-info beside the sources
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".git", ".venv", "build", "*.egg-info", "demo",
                                                                "__pycache__", ".pytest_cache"))
    target = tmp_path / "site"
    out = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--disable-pip-version-check",
                          "--target", str(target), str(source)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import wrapper; "
            "from wrapper.run.templating import _template_dir; from wrapper.run.lammps.plugin_build import sources; "
            "assert wrapper.__file__.startswith(sys.argv[1]), wrapper.__file__; "
            "assert str(_template_dir()).startswith(sys.argv[1]) and (_template_dir() / 'compress.lmp.j2').is_file(); "
            "names = {p.name for p in sources()}; assert 'bond_musen_elastic.cpp' in names, names; "
            "assert all(str(p).startswith(sys.argv[1]) for p in sources())")
    check = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, text=True, cwd=tmp_path)
    assert check.returncode == 0, check.stderr[-2000:]
    assert (target / "wrapper" / "run" / "lammps" / "plugin" / "README.md").is_file()


def _imports(path: Path) -> set[str]:
    """The wrapper modules a file imports (at module level or in functions; not the
    imports under ``if TYPE_CHECKING:``, which never run)."""
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING"
            for n in ast.walk(node)}
    found = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "wrapper":
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "wrapper")
    return found


def test_no_import_cycles_between_modules():
    modules = {}
    for path in (ROOT / "wrapper").rglob("*.py"):
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        modules[name] = path
    graph = {name: {d for d in _imports(path) if d in modules and d != name} for name, path in modules.items()}
    cycles = []

    def visit(name, path):
        for dep in graph[name]:
            if dep in path:
                cycles.append(" -> ".join(path[path.index(dep):] + [dep]))
            elif dep not in done:
                done.add(dep)
                visit(dep, path + [dep])

    done: set[str] = set()
    for name in sorted(graph):
        if name not in done:
            done.add(name)
            visit(name, [name])
    assert not cycles, "import cycles:\n" + "\n".join(cycles)
