"""The model identity: which code made a result.

A run's id (``wrapper.campaign.study``) says *what* was run: the agglomerate, the settings,
the direction. It does not say *with which code*: after an upgrade the same id may give
other numbers, and a resumed study would mix runs of two models in one table without a
word. So every result records the identity of the code that decides its numbers, in three
parts, each the SHA-256 of the source files behind it:

``generator``   ``wrapper/microstructure`` (packing, bond network): the agglomerates
``simulation``  ``wrapper/deck``, ``wrapper/run`` (engines, driver, the compiled models'
                C++ sources), the Jinja templates and the LAMMPS wheel's version: the run
``analysis``    ``wrapper/analysis``: breakage, fragments, the numbers in ``result.json``

with the package version beside them. Any change of a source file (a comment too) makes a
new identity: the check is strict, and cheap to override where a change is known to keep
the numbers (``study run --accept-stale``). Where only the analysis differs, ``study
reanalyze`` brings the runs up to date without running them again.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

PACKAGE = Path(__file__).resolve().parent  # wrapper/
#: The folders (relative to the package) and files behind each part.
PARTS: dict[str, tuple[str, ...]] = {
    "generator": ("microstructure",),
    "simulation": ("deck", "run", "templates"),
    "analysis": ("analysis",),
}
SUFFIXES = (".py", ".j2", ".cpp", ".h")


def _template_dir() -> Path:
    """The Jinja templates the decks are rendered from, found as the deck code finds them
    (``wrapper/templates`` once installed, the top-level ``templates/`` in a checkout)."""
    for folder in (PACKAGE / "templates", PACKAGE.parent / "templates"):
        if (folder / "compress.lmp.j2").is_file():
            return folder
    return PACKAGE / "templates"


def _files(folder: str) -> list[tuple[str, Path]]:
    root = _template_dir() if folder == "templates" else PACKAGE / folder
    return sorted((f"{folder}/{p.relative_to(root).as_posix()}", p) for p in root.rglob("*")
                  if p.is_file() and p.suffix in SUFFIXES and "__pycache__" not in p.parts)


def _lammps_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("lammps")
    except PackageNotFoundError:
        return "unknown"


@lru_cache(maxsize=1)
def code_identity() -> dict[str, Any]:
    """The identity of the code in this process: ``version`` and a short hash per part."""
    from wrapper import __version__

    parts = {}
    for part, folders in PARTS.items():
        h = hashlib.sha256()
        for folder in folders:
            for name, path in _files(folder):
                h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
        if part == "simulation":
            h.update(b"lammps " + _lammps_version().encode())
        parts[part] = h.hexdigest()[:16]
    return {"version": __version__, **parts}


def identity_differences(recorded: Mapping[str, Any] | None, current: Mapping[str, Any] | None = None) -> list[str]:
    """The parts in which a recorded identity differs from ``current`` (this code's by
    default): ``["simulation", "analysis"]``, ``["unrecorded"]`` for a result of code that
    recorded none, ``[]`` for the same code. The version alone does not count."""
    current = current or code_identity()
    if not isinstance(recorded, Mapping):
        return ["unrecorded"]
    return [part for part in PARTS if recorded.get(part) != current.get(part)]


def describe(recorded: Mapping[str, Any] | None) -> str:
    """``version 0.2.0 (generator 3fa2..., ...)`` for messages."""
    if not isinstance(recorded, Mapping):
        return "no recorded identity"
    parts = ", ".join(f"{p} {recorded.get(p, '?')}" for p in PARTS)
    return f"version {recorded.get('version', '?')} ({parts})"
