"""The studies shipped with the package (``wrapper/campaign/studies/*.toml``).

A module of its own, free of the study machinery's imports, so that the command line can
name the shipped studies in its help without loading numpy and scipy at start-up.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def shipped_studies() -> list[str]:
    """Names of the shipped studies (``table2``, ``homogeneous``, ...), sorted."""
    folder = resources.files("wrapper.campaign") / "studies"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def shipped_study(name: str) -> Path | None:
    """Path of a shipped study by name (``table2``, ``homogeneous``, ...), or None."""
    candidate = resources.files("wrapper.campaign") / "studies" / f"{Path(name).stem}.toml"
    return Path(str(candidate)) if candidate.is_file() and Path(name).suffix in ("", ".toml") and not Path(name).parent.parts else None
