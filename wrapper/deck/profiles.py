"""Named sets of compression settings (profiles), and settings tables merged on top of one.

A profile replaces some defaults of :class:`~wrapper.deck.settings.SimulationSettings`;
explicit settings (a config file, a study's tables, command-line options) replace the
profile's values in turn. ``profile = "lammps"`` in a config file or a study's
``[compression]`` table, or ``coreshell compress --profile lammps``, picks one.

``default``  MUSEN's models as the paper's engine computes them, compiled into LAMMPS
             (``wrapper/run/lammps/plugin``): ``bond_style musen/elastic`` (incremental
             forces and moments, MUSEN's two breakage criteria in every step, no
             damping), ``pair_style musen/hertz-mindlin`` and ``fix musen/wall`` (MUSEN's
             Hertz-Mindlin contacts between spheres and with the platens, with its
             rolling resistance in the same pass); the deck alone is the whole
             simulation. Measured against MUSEN itself in ``docs/musen.md``.
``granular`` the default before MUSEN's contact law was compiled: the compiled bond and
             rolling with LAMMPS's own Hertz-Mindlin (``pair_style granular``, ``fix
             wall/gran``) for the contacts; kept so every comparison can be run again.
``lammps``   the LAMMPS-native model of ``docs/compression.md``: the stock
             ``bpm/rotational`` bond with its own breakage rule (one sum of four
             ratios), bonds damped at 0.1 of critical, LAMMPS's rolling spring-slider.
             Needs no compiler. (The default before the compiled model; tables and
             run records from then name it ``default``.)

The driver-side ``musen`` profile (MUSEN's rules applied by the Python driver around the
stock bond) was retired once the compiled models matched MUSEN (:data:`RETIRED`); the
tables it made stay in ``docs/`` as data.
"""

from __future__ import annotations

from typing import Any, Mapping

from wrapper.errors import ParameterError
from wrapper.microstructure.parameters import reject_unknown_keys

PROFILES: dict[str, dict[str, dict[str, Any]]] = {
    "default": {},
    "granular": {"contact": {"model": "granular"}},
    "lammps": {
        "binder": {"bond_model": "bpm/rotational", "breakage_rule": "sum", "damping_ratio": 0.1},
        "contact": {"model": "granular", "rolling_model": "sds"},
    },
}

#: Profiles that no longer exist: name -> why, for the error that names them.
RETIRED = {
    "musen": "the driver-side MUSEN rules, retired after commit 00818fe; the default is MUSEN's model, "
             "compiled into LAMMPS",
}


def resolve_profile(name: Any, data: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """The tables of ``data`` on top of the profile ``name`` (section -> key -> value)."""
    if not isinstance(name, str) or name not in PROFILES:
        why = f" ({RETIRED[name]})" if isinstance(name, str) and name in RETIRED else ""
        raise ParameterError(f"profile must be one of {', '.join(PROFILES)}, got {name!r}{why}")
    sections = set(PROFILES[name]) | set(data) | {"compression"}
    merged = {s: {**PROFILES[name].get(s, {}), **dict(data.get(s, {}))} for s in sections}
    merged["compression"]["profile"] = name
    return merged


def profile_tables(data: Mapping[str, Any], sections: set[str]) -> dict[str, dict[str, Any]]:
    """The settings tables ``data`` (TOML-like, of the sections ``sections``) on top of the
    profile they name: ``profile`` in the ``compression`` table, or at the top level (as in
    a ``coreshell compress --config`` file), ``default`` if neither does; its values replace
    the defaults, and every value given explicitly replaces the profile's."""
    data = dict(data)
    top = data.pop("profile", None)
    reject_unknown_keys("settings section", data, sections)
    for name, table in data.items():
        if not isinstance(table, Mapping):
            raise ParameterError(f"[{name}] must be a table")
    named = data.get("compression", {}).get("profile")
    if top is not None and named is not None and top != named:
        raise ParameterError(f"two profiles given: {top!r} and [compression] profile = {named!r}")
    profile = named if named is not None else top
    return resolve_profile("default" if profile is None else profile, data)


def move_to_profile(tables: dict[str, dict[str, Any]], defaults: dict[str, dict[str, Any]],
                    name: str) -> dict[str, dict[str, Any]]:
    """Settings tables (``to_dict()``, on the profile their ``compression.profile`` names)
    moved to the profile ``name``: every value that is the current profile's (or the
    default, ``defaults``, where the profile does not set it) becomes the new profile's;
    values set explicitly stay."""
    old = resolve_profile(tables["compression"]["profile"], {})
    new = resolve_profile(name, {})
    data = {section: dict(table) for section, table in tables.items()}
    for section, table in data.items():
        for key, value in table.items():
            if key == "profile" and section == "compression":
                continue
            before = old.get(section, {}).get(key, defaults[section][key])
            after = new.get(section, {}).get(key, defaults[section][key])
            if value == before:
                table[key] = after
    data["compression"]["profile"] = name
    return data
