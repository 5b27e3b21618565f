"""The impact test (`coreshell impact`): deck, stop rule, records, bad input."""

from __future__ import annotations

import json
import math
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

from wrapper.cli import main
from wrapper.deck.settings import SimulationSettings
from wrapper.microstructure.io import read_agglomerate
from wrapper.run import impact
from wrapper.run.lammps.deck import render_impact
from wrapper.run.lammps.loader import lmp_executable
from wrapper.run.outputs import IMPACT_COLUMNS

QUICK = {"impact": {"velocity": 10.0, "max_time": 2e-4, "settle_time": 2e-5, "sample_time": 1e-6}}


@pytest.fixture(scope="module")
def run_dir(agg_dir):
    out = agg_dir.parent / "run"
    impact(agg_dir, out, SimulationSettings.from_mapping(QUICK), (0.0, 0.0, -1.0), progress=False)
    return out


def test_deck_starts_every_sphere_at_the_velocity_just_above_the_target(agg_dir):
    agg = read_agglomerate(agg_dir)
    settings = SimulationSettings.from_mapping({"impact": {"velocity": 12.0, "angle": 30.0}})
    deck = render_impact(agg, settings, (1.0, 0.0, 0.0))
    lines = deck.data.splitlines()
    start = lines.index("Velocities") + 2
    velocities = np.array([[float(v) for v in line.split()[1:4]] for line in lines[start:start + agg.n_particles]])
    expected = 12.0 * np.array([math.sin(math.radians(30)), 0.0, -math.cos(math.radians(30))])
    np.testing.assert_allclose(velocities, np.tile(expected, (agg.n_particles, 1)), rtol=1e-15)
    atoms = lines.index("Atoms # bpm/sphere") + 2
    body = np.array([[float(v) for v in line.split()[3:8]] for line in lines[atoms:atoms + agg.n_particles]])
    z_low = np.min(body[:, 4] - body[:, 0] / 2)
    assert z_low - deck.meta["z_target"] == pytest.approx(settings.impact.target_gap, rel=1e-9)
    # The direction (1, 0, 0) of the agglomerate points at the target: -z in the deck.
    rotation = np.array(deck.meta["rotation"])
    np.testing.assert_allclose(rotation @ [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], atol=1e-15)
    assert deck.meta["mass_specific_energy"] == pytest.approx(0.5 * 12.0**2)
    # The time step resolves the smallest sphere's Hertz contact on the target.
    assert deck.meta["timestep"] <= deck.meta["contact_time_smallest"] / settings.impact.contact_steps
    # The target: MUSEN's particle-wall Hertz-Mindlin compiled (the default), LAMMPS's
    # granular wall in the profile granular.
    assert f"plane z lo {deck.meta['z_target']!r}" in deck.text
    assert "fix             target all musen/wall " in deck.text and "wall/gran" not in deck.text
    granular = render_impact(agg, SimulationSettings.from_mapping({"profile": "granular"}), (1.0, 0.0, 0.0))
    assert "fix             target all wall/gran granular hertz/material" in granular.text


def test_run_records_the_impact_and_stops_when_settled(run_dir, agg_dir):
    record = json.loads((run_dir / "run.json").read_text())
    assert record["status"] == "ok" and record["test"] == "impact" and record["stop_reason"] == "settled"
    table = pd.read_csv(run_dir / "impact.csv")
    assert tuple(table.columns) == IMPACT_COLUMNS
    agg = read_agglomerate(agg_dir)
    # Before the contact the kinetic energy is 1/2 M v^2; the target is pushed (load > 0)
    # while spheres touch it and not at all once the run has settled.
    assert table.kinetic_energy.iloc[0] == pytest.approx(record["deck"]["kinetic_energy"], rel=1e-12)
    touching = table.target_contacts > 0
    peak = table.force_target.max()
    # (at the very end of a contact the damping pulls a little: the normal force of a
    # damped Hertz contact turns slightly negative before the spheres separate)
    assert touching.any() and peak > 0 and (table.force_target[touching] > -1e-3 * peak).all()
    assert (table.force_target[~touching] == 0).all()
    settle = record["deck"]["settle_steps"] * record["deck"]["timestep"]
    quiet = table.time > table.time[touching].max()
    assert table.time.iloc[-1] - table.time[touching].max() >= settle - 2 * record["deck"]["sample_every"] * record["deck"]["timestep"]
    assert quiet.any() and record["steps_done"] < record["deck"]["max_steps"]
    # The agglomerate rebounds: less kinetic energy than it came with, moving up at the end.
    final = pd.read_csv(run_dir / "final_state.csv")
    assert len(final) == agg.n_particles and final.id.tolist() == list(range(agg.n_particles))
    assert table.kinetic_energy.iloc[-1] < table.kinetic_energy.iloc[0]
    assert np.average(final.vz, weights=final.mass) > 0
    broken = pd.read_csv(run_dir / "broken_bonds.csv")
    assert table.bonds_intact.iloc[-1] == len(agg.bonds) - len(broken)


def test_kept_deck_rerun_by_lmp_is_identical(run_dir, tmp_path):
    for name in ("in.impact", "agglomerate.data", "musen_plugin.so"):
        shutil.copy(run_dir / name, tmp_path / name)
    subprocess.run([lmp_executable(), "-in", "in.impact", "-log", "log.lammps", "-screen", "none"],
                   cwd=tmp_path, check=True)
    for name in ("impact.txt", "final.dump"):
        assert (tmp_path / name).read_bytes() == (run_dir / name).read_bytes(), name


def test_max_time_ends_a_run_that_never_settles(agg_dir, tmp_path):
    # 1 mm above the target at 10 m/s: 100 us to get there, 20 us simulated.
    settings = SimulationSettings.from_mapping({"impact": {"velocity": 10.0, "max_time": 2e-5, "settle_time": 1e-5,
                                                           "target_gap": 1e-3}})
    record = impact(agg_dir, tmp_path / "run", settings, progress=False)
    assert record["stop_reason"] == "max_time" and record["steps_done"] == record["deck"]["max_steps"]
    assert (pd.read_csv(tmp_path / "run" / "impact.csv").target_contacts == 0).all()  # it never got there


@pytest.mark.parametrize("args, message", [
    (["--velocity", "0"], "velocity must be > 0"),
    (["--velocity", "-3"], "velocity must be > 0"),
    (["--velocity", "inf"], "velocity must be finite"),
    (["--angle", "90"], "angle must lie in [0, 90)"),
    (["--angle", "-5"], "angle must lie in [0, 90)"),
    (["--profile", "musen"], "invalid choice"),
])
def test_cli_bad_input_one_line_nothing_written(agg_dir, tmp_path, capsys, args, message):
    out = tmp_path / "run"
    try:
        code = main(["impact", str(agg_dir), "--out", str(out), *args])
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.strip().count("\n") <= 1 + ("usage" in err)
    assert not out.exists()


def test_config_unknown_key_refused(agg_dir, tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text("[impact]\nvelocity = 5.0\nspeed = 1.0\n")
    assert main(["impact", str(agg_dir), "--out", str(tmp_path / "run"), "--config", str(config)]) == 2
    assert "unknown" in capsys.readouterr().err and not (tmp_path / "run").exists()


def test_analyze_an_impact_run(run_dir, capsys):
    assert main(["analyze", str(run_dir)]) == 0
    assert "impact at 10 m/s (W_m 50 J/kg)" in capsys.readouterr().out
    result = json.loads((run_dir / "fragments.json").read_text())
    assert result["test"] == "impact" and result["mass_specific_energy"] == pytest.approx(50.0)
    assert result["peak_force"] > 0 and result["contact_duration"] > 0
    assert 0 < result["rebound_ratio"] <= 1.0  # the largest fragment moves away, slower than it came
    end = result["end"]
    broken = pd.read_csv(run_dir / "broken_bonds.csv")
    assert end["n_broken_bonds"] == len(broken) and end["damage_ratio"] == pytest.approx(len(broken) / end["n_bonds"])
    assert end["size_distribution"]["q3"][-1] == pytest.approx(1.0)
    assert (run_dir / "fragments.png").is_file()


IMPACT_STUDY = """
[study]
name = "impact_tiny"
test = "impact"
seed = 7
agglomerates = 1
directions = 2

[agglomerate]
radius = 0.6e-3
r_large = 0.16e-3
r_small = 0.08e-3
core_mixing = 0.7

[impact]
velocity = [5.0, 60.0]
max_time = 1e-4
settle_time = 2e-5
"""


def test_impact_study_sweeps_the_velocity_and_reports(tmp_path):
    import tomllib

    from wrapper.campaign.report import study_report
    from wrapper.campaign.runner import run_study
    from wrapper.campaign.study import Study

    study = Study.from_mapping(tomllib.loads(IMPACT_STUDY))
    plan = study.run_plan()
    assert len(plan) == 4 and len({r.run_id for r in plan}) == 4
    assert sorted({r.settings_values["impact.velocity"] for r in plan}) == [5.0, 60.0]
    assert {r.simulation.impact.velocity for r in plan} == {5.0, 60.0}
    # A compression study's runs keep their ids (no test key, no settings sweep).
    assert Study.from_toml("demo").run_plan()[0].run_id == Study.from_dict(Study.from_toml("demo").to_dict()).run_plan()[0].run_id
    counts = run_study(study, tmp_path / "study", workers=2, progress=False)
    assert counts["finished"] == 4
    table = pd.read_csv(tmp_path / "study" / "results.csv")
    assert (table["impact.velocity"] == table.velocity).all()
    assert table.mass_specific_energy.tolist() == pytest.approx((0.5 * table.velocity**2).tolist())
    slow, fast = table[table.velocity == 5.0], table[table.velocity == 60.0]
    assert not slow.broken.any() and (slow.damage_ratio == 0).all()
    assert (fast.damage_ratio > slow.damage_ratio.max()).all()  # faster impacts break more bonds
    # Resumed from its folder (study.json) the study is the same study.
    again = run_study(Study.from_dict(json.loads((tmp_path / "study" / "study.json").read_text())),
                      tmp_path / "study", workers=2, progress=False)
    assert again["ran_now"] == {"finished": 0, "failed": 0}
    report = study_report(tmp_path / "study").read_text()
    assert "## Vogel and Peukert's master curve" in report and "| 60 | 2 |" in report
    for name in ("impact_probability.png", "impact_damage.png", "impact_sizes.png", "master_curve.csv"):
        assert (tmp_path / "study" / "report" / name).is_file()
