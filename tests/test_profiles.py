"""Profiles (named sets of settings): merging, explicit values, the run ids they keep,
the profile retired, and the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lammps_cases import SMALL
from wrapper import generate_agglomerate
from wrapper.campaign.study import Study
from wrapper.cli import main
from wrapper.deck.records import LATER_SETTINGS, settings_from_record, settings_identity
from wrapper.deck.settings import SimulationSettings
from wrapper.errors import ParameterError
from wrapper.microstructure.io import write_agglomerate
from wrapper.run.lammps.deck import render_deck


def test_profile_sets_its_values_and_explicit_values_win():
    s = SimulationSettings.from_mapping({"profile": "lammps"})
    assert s.binder.bond_model == "bpm/rotational" and s.binder.breakage_rule == "sum"
    assert s.binder.damping_ratio == 0.1 and s.contact.rolling_model == "sds" and s.compression.profile == "lammps"
    # The rest stays at the defaults.
    assert s.contact == SimulationSettings().contact.__class__(model="granular", rolling_model="sds")
    assert s.particles == SimulationSettings().particles and s.wall == SimulationSettings().wall
    s = SimulationSettings.from_mapping({"compression": {"profile": "lammps", "speed": 0.2},
                                         "binder": {"damping_ratio": 0.05}})
    assert s.binder.damping_ratio == 0.05 and s.binder.bond_model == "bpm/rotational" and s.compression.speed == 0.2
    # A resolved profile reads back as itself (run folders and study jobs store to_dict()).
    assert SimulationSettings.from_mapping(s.to_dict()) == s
    assert settings_from_record(s.to_dict()) == s


@pytest.mark.parametrize("data, message", [
    ({"profile": "mucen"}, "profile must be one of default, granular, lammps"),
    ({"profile": "lammps", "compression": {"profile": "default"}}, "two profiles"),
    ({"binder": {"breakage_rule": "max"}}, "breakage_rule must be one of"),
    ({"binder": {"breakage_rule": 1}}, "breakage_rule must be one of"),
    ({"compression": {"engine": "edem"}}, "engine must be one of"),
    ({"contact": {"spin_drag": 1.0}}, "spin_drag must lie in"),
    ({"contact": {"spin_drag": -0.1}}, "spin_drag must lie in"),
    ({"contact": {"rolling_model": "constant"}}, "rolling_model must be one of"),
    # What the retired profile musen was made of is gone with it.
    ({"profile": "musen"}, "profile must be one of default, granular, lammps, got 'musen' .the driver-side MUSEN rules"),
    ({"contact": {"rolling_model": "musen"}}, "rolling_model must be one of sds, musen/rolling"),
    ({"profile": "lammps", "binder": {"breakage_rule": "musen"}}, "bpm/rotational\" breaks by LAMMPS's sum"),
    ({"compression": {"check_every": 10}}, "unknown .compression. key.s.: check_every"),
])
def test_bad_profile_settings(data, message):
    with pytest.raises(ParameterError, match=message):
        SimulationSettings.from_mapping(data)


def test_records_drop_the_retired_settings():
    # Every record of the code before the retirement holds compression.check_every; it
    # did nothing outside the retired profile, so such a record reads as it ran.
    record = SimulationSettings().to_dict()
    record["compression"]["check_every"] = 10
    assert settings_from_record(record) == SimulationSettings()
    record["compression"]["profile"] = "musen"
    with pytest.raises(ParameterError, match="got 'musen'"):
        settings_from_record(record)


def test_profile_is_not_changed_after_reading():
    with pytest.raises(ParameterError, match="profile is chosen when settings are read"):
        SimulationSettings().replace("compression", profile="lammps")


def test_run_ids_of_existing_studies_are_unchanged():
    # Pinned from the code before the later settings existed (commit 8e88444), when table2
    # ran in the LAMMPS-native model (then the profile "default", now "lammps"): back on
    # it, its runs are the same runs (the ids of docs/results/variants/table2_default.csv).
    plan = Study.from_toml("table2").scaled(overrides={"compression.profile": "lammps"}).run_plan()
    assert (plan[0].run_id, plan[-1].run_id, len(plan)) == ("b10bd3a1d909ead4", "7899ab9bbe12b312", 2200)
    assert Study.from_toml("table2").run_plan()[0].run_id != plan[0].run_id  # shipped: the compiled model
    identity = settings_identity(SimulationSettings.from_mapping({"profile": "lammps"}))
    for section, keys in LATER_SETTINGS.items():
        assert not set(keys) & set(identity.get(section, {}))
    assert settings_identity(SimulationSettings())["binder"]["bond_model"] == "musen/elastic"


def test_with_profile_moves_only_the_profiles_values():
    native = SimulationSettings.from_mapping({"compression": {"profile": "lammps", "speed": 0.2},
                                              "contact": {"friction": 0.3}})
    back = native.with_profile("default")
    # The friction and the speed were set explicitly: they stay; the bond and rolling
    # models and the damping were the profile's: they become the default's.
    assert back.compression.profile == "default" and back.compression.speed == 0.2 and back.contact.friction == 0.3
    assert back.binder.damping_ratio == 0.0 and back.contact.rolling_model == "musen/rolling"
    assert back.binder.bond_model == "musen/elastic" and back.binder.breakage_rule == "musen"
    assert back.with_profile("lammps") == native
    lammps = SimulationSettings.from_mapping({"profile": "lammps"})
    assert SimulationSettings().with_profile("lammps") == lammps
    assert lammps.with_profile("default") == SimulationSettings()
    with pytest.raises(ParameterError, match="profile must be one of"):
        SimulationSettings().with_profile("mucen")
    with pytest.raises(ParameterError, match="profile must be one of"):
        Study.from_toml("table2").scaled(overrides={"compression.profile": "musen"})


def test_study_compression_table_takes_a_profile():
    study = Study.from_mapping({"study": {"name": "p"}, "agglomerate": {"core_mixing": 0.7},
                                "compression": {"profile": "lammps"}})
    assert study.simulation.binder.breakage_rule == "sum"
    base = Study.from_mapping({"study": {"name": "p"}, "agglomerate": {"core_mixing": 0.7}})
    assert study.run_plan()[0].run_id != base.run_plan()[0].run_id


@pytest.fixture(scope="module")
def small():
    return generate_agglomerate(SMALL, 5)


def test_spin_drag_in_the_deck(small):
    # The spin drag (an option): gamma = c I / dt of a small sphere, scaled by the inertia ratio.
    default = render_deck(small)
    assert not any("viscous/sphere" in line for line in default.text.splitlines())
    drag = render_deck(small, SimulationSettings.from_mapping({"contact": {"spin_drag": 0.5}}))
    (line,) = [line.split() for line in drag.text.splitlines() if "viscous/sphere" in line]
    inertia = 0.4 * 2500 * 4 / 3 * np.pi * np.array([SMALL.r_large, SMALL.r_small]) ** 5
    assert float(line[4]) == pytest.approx(0.5 * inertia[1] / drag.meta["timestep"], rel=1e-12)
    assert line[5:7] == ["scale", "1"] and float(line[7]) == pytest.approx(32.0)


def test_cli_profile_and_engine(small, tmp_path, capsys, monkeypatch):
    write_agglomerate(small, tmp_path / "agg")
    for name in ("mucen", "musen"):  # (musen: the retired profile)
        for command in ("compress", "impact"):
            with pytest.raises(SystemExit) as exit_info:
                main([command, str(tmp_path / "agg"), "--out", str(tmp_path / "r"), "--profile", name])
            err = capsys.readouterr().err
            assert exit_info.value.code == 2 and err.count("\n") == 1 and "invalid choice" in err
            assert "'default', 'granular', 'lammps'" in err
    config = tmp_path / "c.toml"
    config.write_text('profile = "musen"\n[compression]\nmax_deformation = 0.002\n')
    assert main(["compress", str(tmp_path / "agg"), "--out", str(tmp_path / "r"), "--config", str(config)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "profile must be one of default, granular, lammps, got 'musen'" in err
    assert not (tmp_path / "r").exists()
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    assert main(["compress", str(tmp_path / "agg"), "--out", str(tmp_path / "r"), "--engine", "musen"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "CMUSEN not found on PATH" in err
    assert not (tmp_path / "r").exists()
    # CMUSEN runs its job to the end: an early stop is refused, not ignored.
    assert main(["compress", str(tmp_path / "agg"), "--out", str(tmp_path / "r"), "--engine", "musen",
                 "--early-stop"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "early_stop is not available with engine" in err
    assert not (tmp_path / "r").exists()
    monkeypatch.undo()
    config.write_text('profile = "default"\n[binder]\ndamping_ratio = 0.05\n[compression]\nmax_deformation = 0.002\n')
    assert main(["compress", str(tmp_path / "agg"), "--out", str(tmp_path / "r2"), "--config", str(config),
                 "--profile", "lammps", "--quiet"]) == 0
    record = json.loads((tmp_path / "r2" / "run.json").read_text())
    assert record["settings"]["compression"]["profile"] == "lammps"
    assert record["settings"]["binder"]["damping_ratio"] == 0.05 and record["settings"]["binder"]["breakage_rule"] == "sum"
