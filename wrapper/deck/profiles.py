"""Named sets of compression settings (profiles).

A profile replaces some defaults of :class:`~wrapper.deck.settings.SimulationSettings`;
explicit settings (a config file, a study's tables, command-line options) replace the
profile's values in turn. ``profile = "musen"`` in a config file or a study's
``[compression]`` table, or ``coreshell compress --profile musen``, picks one.

``default``  the LAMMPS-native model of ``docs/compression.md``: ``bpm/rotational``'s own
             breakage rule (one sum of four ratios) and bonds damped at 0.1 of critical.
``musen``    as close to MUSEN's models (the paper's engine) as the installed LAMMPS
             allows: MUSEN's breakage rule (normal with bending *or* shear with
             twisting, ``wrapper.deck.bond_rule``), undamped bonds, as MUSEN's
             ``ModelSBElastic``, and MUSEN's rolling resistance (a torque against each
             sphere's own spin, applied by the driver: ``contact.rolling_model``).
             Measured against MUSEN itself in ``docs/musen.md``.
``musen-plugin``  MUSEN's elastic bond and rolling resistance compiled into LAMMPS
             (``wrapper/run/plugin``): ``bond_style musen/elastic`` with MUSEN's
             incremental forces and moments and both breakage criteria in every
             step, and ``fix musen/rolling`` in every step; no driver-side checks, so
             the deck alone is the whole simulation.
"""

from __future__ import annotations

from typing import Any, Mapping

from wrapper.errors import ParameterError

PROFILES: dict[str, dict[str, dict[str, Any]]] = {
    "default": {},
    "musen": {
        "binder": {"breakage_rule": "musen", "damping_ratio": 0.0},
        "contact": {"rolling_model": "musen"},
    },
    "musen-plugin": {
        "binder": {"bond_model": "musen/elastic", "breakage_rule": "musen", "damping_ratio": 0.0},
        "contact": {"rolling_model": "musen/rolling"},
    },
}


def resolve_profile(name: Any, data: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """The tables of ``data`` on top of the profile ``name`` (section -> key -> value)."""
    if not isinstance(name, str) or name not in PROFILES:
        raise ParameterError(f"profile must be one of {', '.join(PROFILES)}, got {name!r}")
    sections = set(PROFILES[name]) | set(data) | {"compression"}
    merged = {s: {**PROFILES[name].get(s, {}), **dict(data.get(s, {}))} for s in sections}
    merged["compression"]["profile"] = name
    return merged
