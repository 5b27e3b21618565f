"""LAMMPS compressions of a small agglomerate (about 150 spheres, seconds per run)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from wrapper.analysis.fragments import fragment_labels, fragment_state
from wrapper.deck.settings import SimulationSettings
from wrapper.microstructure.io import read_agglomerate
from wrapper.run import LammpsError, compress
from wrapper.run.lammps.loader import lmp_executable

FAST = SimulationSettings().replace("compression", speed=1.0, max_deformation=0.2)


@pytest.fixture(scope="module")
def run_dir(agg_dir):
    out = agg_dir.parent / "run"
    compress(agg_dir, out, FAST.replace("compression", dump_every=1000), progress=False)
    return out


def _tables(run_dir):
    return pd.read_csv(run_dir / "force.csv"), pd.read_csv(run_dir / "broken_bonds.csv")


def test_files_and_record(run_dir):
    for name in ("in.compress", "agglomerate.data", "force.csv", "broken_bonds.csv", "run.json",
                 "log.lammps", "spheres.dump", "bonds.dump"):
        assert (run_dir / name).is_file(), name
    force, broken = _tables(run_dir)
    assert list(force.columns) == ["time", "displacement", "deformation", "force_top", "force_bottom", "bonds_intact"]
    assert list(broken.columns) == ["time", "i", "j", "mode", "normal_stress", "tangential_stress", "region_i",
                                    "region_j"]
    record = json.loads((run_dir / "run.json").read_text())
    assert record["status"] == "ok"
    assert record["steps_done"] == record["deck"]["steps"]
    assert record["lammps_version"] >= 20250722
    assert record["deck"]["timestep"] > 0 and record["wall_time"] > 0
    assert record["settings"]["compression"]["speed"] == 1.0


def test_force_curve_complete_and_consistent(run_dir, agg_dir):
    force, broken = _tables(run_dir)
    record = json.loads((run_dir / "run.json").read_text())
    deck = record["deck"]
    assert len(force) == deck["steps"] // deck["sample_every"] + 1
    assert np.all(np.diff(force.time) > 0)
    np.testing.assert_allclose(force.displacement, force.time * 1.0, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(force.deformation, force.displacement / deck["height"], rtol=1e-9)
    assert force.deformation.iloc[-1] == pytest.approx(0.2, abs=0.002)
    # Intact bonds: the initial count minus the bonds broken up to each sample.
    agg = read_agglomerate(agg_dir)
    assert force.bonds_intact.iloc[0] == len(agg.bonds)
    dt = deck["timestep"]
    broken_by = np.searchsorted(np.sort(broken.time.to_numpy()), force.time.to_numpy() + 0.5 * dt)
    np.testing.assert_array_equal(force.bonds_intact, len(agg.bonds) - broken_by)


def test_broken_bonds_are_bonds_of_the_agglomerate(run_dir, agg_dir):
    _, broken = _tables(run_dir)
    agg = read_agglomerate(agg_dir)
    assert len(broken) > 0, "the test case should break some bonds"
    bonds = {tuple(b) for b in agg.bonds}
    pairs = list(zip(broken.i, broken.j))
    assert set(pairs) <= bonds
    assert len(set(pairs)) == len(pairs)
    assert np.all(np.diff(broken.time) >= 0)


def test_load_rises_from_zero(run_dir):
    force, _ = _tables(run_dir)
    peak = force.force_top.max()
    assert peak > 0.1  # newtons, for this 1.2 mm agglomerate
    assert abs(force.force_top.iloc[0]) < 1e-3 * peak
    early = force[force.deformation < 0.02]
    assert early.force_top.iloc[-1] > early.force_top.iloc[len(early) // 2] > 0


def test_platen_forces_agree_before_first_break(run_dir):
    force, broken = _tables(run_dir)
    before = force[force.time < broken.time.min()]
    loaded = before[before.deformation > 0.5 * before.deformation.max()]
    assert len(loaded) > 20
    assert loaded.force_bottom.mean() == pytest.approx(loaded.force_top.mean(), rel=0.03)
    assert np.max(np.abs(loaded.force_top - loaded.force_bottom)) < 0.15 * before.force_top.max()


def test_dumps_are_readable_frames(run_dir, agg_dir):
    agg = read_agglomerate(agg_dir)
    record = json.loads((run_dir / "run.json").read_text())
    text = (run_dir / "spheres.dump").read_text().splitlines()
    frames = [k for k, line in enumerate(text) if line == "ITEM: TIMESTEP"]
    assert len(frames) == record["deck"]["steps"] // 1000 + 1
    assert text[frames[0] + 3] == str(agg.n_particles)
    assert text[frames[0] + 8].split()[2:8] == ["id", "type", "radius", "x", "y", "z"]
    bonds = (run_dir / "bonds.dump").read_text().splitlines()
    counts = [int(bonds[k + 3]) for k, line in enumerate(bonds) if line == "ITEM: TIMESTEP"]
    assert counts[0] == len(agg.bonds) and counts[-1] < counts[0]


def test_kept_deck_rerun_by_lmp_is_identical(run_dir, tmp_path):
    for name in ("in.compress", "agglomerate.data", "musen_plugin.so"):
        shutil.copy(run_dir / name, tmp_path / name)
    subprocess.run([lmp_executable(), "-in", "in.compress", "-log", "log.lammps", "-screen", "none"],
                   cwd=tmp_path, check=True)
    assert (tmp_path / "force.txt").read_bytes() == (run_dir / "force.txt").read_bytes()
    assert (tmp_path / "broken_bonds.txt").read_bytes() == (run_dir / "broken_bonds.txt").read_bytes()


def test_direction_z_equals_unrotated(agg_dir, tmp_path):
    short = FAST.replace("compression", max_deformation=0.03)
    compress(agg_dir, tmp_path / "plain", short, progress=False)
    compress(agg_dir, tmp_path / "z", short, (0.0, 0.0, 2.0), progress=False)
    for name in ("agglomerate.data", "force.csv", "broken_bonds.csv"):
        assert (tmp_path / "plain" / name).read_bytes() == (tmp_path / "z" / name).read_bytes()


def test_other_direction_rotates_the_agglomerate(agg_dir, tmp_path):
    short = FAST.replace("compression", max_deformation=0.01)
    record = compress(agg_dir, tmp_path / "x", short, (1.0, 0.0, 0.0), progress=False)
    agg = read_agglomerate(agg_dir)
    # Along x the platens touch the spheres with the extreme x.
    assert record["deck"]["z_top"] == pytest.approx(np.max(agg.positions[:, 0] + agg.radii))
    assert record["deck"]["z_bottom"] == pytest.approx(np.min(agg.positions[:, 0] - agg.radii))


def test_early_stop(agg_dir, tmp_path):
    # (The LAMMPS-native model: this small agglomerate breaks by 35 % in it; in the default
    # compiled model its largest fragment keeps 92 % of the volume.)
    native = SimulationSettings.from_mapping({"profile": "lammps"})
    settings = native.replace("compression", speed=1.0, max_deformation=0.35, early_stop=True, early_stop_margin=0.01)
    record = compress(agg_dir, tmp_path / "early", settings, progress=False)
    assert record["stopped_early"]
    assert record["steps_done"] < record["deck"]["steps"]
    force, broken = _tables(tmp_path / "early")
    assert force.deformation.iloc[-1] >= record["breakage_detected_at"] + 0.01 - 1e-9
    # bpm/rotational records no failure mode (empty), the regions are the agglomerate's.
    assert len(broken) > 0 and broken["mode"].isna().all() and broken.normal_stress.isna().all()
    assert set(broken.region_i) | set(broken.region_j) <= {"core", "shell"} and broken.region_j.notna().all()
    # At the stop the agglomerate is broken by the paper's criterion.
    agg = read_agglomerate(agg_dir)
    intact = {tuple(b) for b in agg.bonds} - set(zip(broken.i, broken.j))
    labels = fragment_labels(agg.n_particles, np.array(sorted(intact)))
    assert fragment_state(labels, 4 / 3 * np.pi * agg.radii**3).broken


def test_two_mpi_ranks(agg_dir, tmp_path):
    short = FAST.replace("compression", max_deformation=0.05)
    serial = compress(agg_dir, tmp_path / "one", short, progress=False)
    record = compress(agg_dir, tmp_path / "two", short, ranks=2, progress=False)
    assert record["status"] == "ok" and record["ranks"] == 2
    a, _ = _tables(tmp_path / "one")
    b, _ = _tables(tmp_path / "two")
    assert len(a) == len(b) and serial["steps_done"] == record["steps_done"]
    # Same physics; the sums run in another order on two ranks.
    assert b.force_top.max() == pytest.approx(a.force_top.max(), rel=0.02)


def test_lammps_error_is_recorded(agg_dir, tmp_path):
    # A time step above the stability limit is refused before LAMMPS now; platens 1 km
    # away make LAMMPS itself fail ("Too many neighbor bins").
    bad = FAST.replace("compression", platen_gap=1e3, max_deformation=0.05)
    with pytest.raises(LammpsError) as info:
        compress(agg_dir, tmp_path / "bad", bad, progress=False)
    assert "ERROR" in info.value.log_tail
    record = json.loads((tmp_path / "bad" / "run.json").read_text())
    assert record["status"] == "failed" and "ERROR" in record["log_tail"]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "wrapper.cli", *args], capture_output=True, text=True)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--direction", "0", "0", "0"], "zero vector"),
        (["--speed", "-1"], "speed must be > 0"),
        (["--speed", "fast"], "invalid float value"),
        (["--max-deformation", "1.5"], "max_deformation"),
        (["--ranks", "0"], "ranks must be >= 1"),
    ],
)
def test_cli_bad_input(agg_dir, tmp_path, args, message):
    out = tmp_path / "run"
    proc = _cli("compress", str(agg_dir), "--out", str(out), *args)
    assert proc.returncode == 2 and message in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("damage", ["missing", "corrupt"])
def test_cli_bad_agglomerate(agg_dir, tmp_path, damage):
    broken = tmp_path / "agg"
    if damage == "corrupt":
        shutil.copytree(agg_dir, broken)
        (broken / "summary.json").write_text("{ not json")
    out = tmp_path / "run"
    proc = _cli("compress", str(broken), "--out", str(out))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert not out.exists()


def test_cli_compress_with_config(agg_dir, tmp_path):
    cfg = tmp_path / "sim.toml"
    cfg.write_text("direction = [0, 1, 0]\n[compression]\nspeed = 1.0\nmax_deformation = 0.01\n[contact]\nfriction = 0.3\n")
    out = tmp_path / "run"
    proc = _cli("compress", str(agg_dir), "--out", str(out), "--config", str(cfg), "--speed", "2.0")
    assert proc.returncode == 0, proc.stderr
    record = json.loads((out / "run.json").read_text())
    assert record["settings"]["compression"]["speed"] == 2.0
    assert record["settings"]["contact"]["friction"] == 0.3
    assert record["deck"]["direction"] == [0.0, 1.0, 0.0]


def test_analyze_real_run(run_dir, agg_dir):
    from wrapper.analysis.run_analysis import analyze_run

    result = analyze_run(run_dir)
    force, broken = _tables(run_dir)
    agg = read_agglomerate(agg_dir)
    assert result.n_bonds == len(agg.bonds)
    assert result.peak_force == pytest.approx(force.force_top.max())
    if result.broken:
        assert 0 < result.deformation_at_breakage <= force.deformation.iloc[-1]
        assert 0 < result.breakage_force <= result.peak_force
        assert result.breakage_energy > 0
        assert result.n_fragments >= 2 and result.largest_fragment_fraction <= 0.9
    else:
        assert result.n_broken_bonds == len(broken)
    assert (run_dir / "breakage.json").exists() and (run_dir / "force.png").exists()
