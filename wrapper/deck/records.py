"""Campaign identity compatibility: how records of earlier code read, what a run's id is made of.

A run's id (``wrapper.campaign.study``) is the digest of its agglomerate, direction and
:func:`settings_identity` of its settings. Settings added after the first study schema
(:data:`LATER_SETTINGS`) are left out of it while they hold the value runs had before they
existed, and so are sections added later that hold only that; the LAMMPS-native model's
profile label too (it was ``default`` when its study folders were written). So the runs
of existing study folders, and of the committed tables in ``docs/results/`` (their
``run_id`` column), keep their ids when a setting is added: add it here with its value
from before.

A record (``run.json``, ``study.json``, a job) holds every setting of its time:
:func:`settings_from_record` reads one that lacks a later setting that setting's value from
before, and drops the settings retired since (:data:`RETIRED_SETTINGS`), so that it reads
as it ran, not with today's defaults.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from wrapper.deck.settings import ImpactSettings, SimulationSettings

#: Settings added after study schema 1, with the value runs had before they existed (what
#: settings_identity() leaves out at that value, and settings_from_record() assumes where a
#: record lacks them).
LATER_SETTINGS = {
    "binder": {"breakage_rule": "sum", "bond_model": "bpm/rotational"},
    "contact": {"spin_drag": 0.0, "rolling_model": "sds", "twisting_model": "marshall", "tangential_damping": 1.0,
                "rolling_cap": False, "model": "granular"},
    "compression": {"engine": "lammps", "profile": "default"},
    "impact": {f.name: f.default for f in dataclasses.fields(ImpactSettings)},
}
#: Whole sections added after study schema 1.
LATER_SECTIONS = ("impact",)
#: Settings that no longer exist, with the value they had in the records that hold them
#: (dropped when such a record is read): ``compression.check_every``, the steps between the
#: driver's checks of the retired profile musen (it did nothing in any other).
RETIRED_SETTINGS = {"compression": {"check_every": 10}}


def settings_from_record(data: Mapping[str, Any]) -> SimulationSettings:
    """Settings as a run or study recorded them (``SimulationSettings.to_dict()`` of their
    time), as they ran: the later settings a record lacks at their value from before, the
    retired ones dropped (records from before the compiled MUSEN bond became the default ran
    ``bpm/rotational``, not today's default)."""
    data = {k: dict(v) if isinstance(v, Mapping) else v for k, v in data.items()}
    for section, keys in RETIRED_SETTINGS.items():
        table = data.get(section)
        if isinstance(table, dict):
            for key in keys:
                table.pop(key, None)
    for section, values in LATER_SETTINGS.items():
        table = data.setdefault(section, {})
        if isinstance(table, dict):
            for key, value in values.items():
                table.setdefault(key, value)
    return SimulationSettings.from_mapping(data)


def settings_identity(settings: SimulationSettings) -> dict[str, Any]:
    """``settings.to_dict()`` without the settings added after the first study schema while
    they hold their value from before: what a run's id is made of."""
    data = settings.to_dict()
    for section, defaults in LATER_SETTINGS.items():
        for key, default in defaults.items():
            if data[section][key] == default:
                del data[section][key]
    # The LAMMPS-native model was the profile "default" when its study folders were
    # written (the label is left out there): under its new name its runs are the same runs.
    if data["compression"].get("profile") == "lammps":
        del data["compression"]["profile"]
    # A section added later that holds only its defaults is no part of the identity.
    for section in LATER_SECTIONS:
        if not data[section]:
            del data[section]
    return data
