"""MUSEN in and out: scene, script and bond map; CMUSEN's outputs -> run folder; the CLI.

The reference cases (six CMUSEN runs of this project's agglomerates) live outside the
repository, in ``../shared/musen-reference`` beside the checkout (or where
``CORESHELL_MUSEN_REFERENCE`` points); their tests skip when the folder is absent. The
other tests build synthetic CMUSEN outputs for a small generated agglomerate.
"""

from __future__ import annotations

import gzip
import json
import math
import os
import shutil
import stat
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wrapper.analysis.run_analysis import analyze_run
from wrapper.cli import main
from wrapper.run.musen.scene import DEFAULT_SAVING_STEP, render_musen, script_path, script_text
from wrapper.run.lammps.deck import render_deck
from wrapper.deck.settings import SimulationSettings
from wrapper.errors import DataError, ParameterError
from wrapper.microstructure.io import read_agglomerate
from wrapper.run.musen.cmusen import MusenError, cmusen_command, run_musen
from wrapper.run.musen.outputs import import_musen
from wrapper.run.outputs import BROKEN_COLUMNS

REFERENCE = Path(os.environ.get(
    "CORESHELL_MUSEN_REFERENCE", Path(__file__).resolve().parents[2] / "shared" / "musen-reference"
))
CASES = ["mC0.0_s1_d001", "mC0.0_s1_d010", "mC0.0_s1_d100", "mC1.0_s1_d001", "mC1.0_s1_d010", "mC1.0_s1_d100"]


@pytest.fixture(params=CASES)
def case(request):
    folder = REFERENCE / request.param
    if not (folder / "case.json").is_file():
        pytest.skip(f"MUSEN reference cases not found at {REFERENCE}")
    return folder


def _direction_args(folder: Path) -> list[str]:
    direction = json.loads((folder / "case.json").read_text())["direction"]
    return ["--direction", *(repr(float(v)) for v in direction)]


def _first_difference(mine: str, reference: str) -> str:
    a, b = mine.splitlines(), reference.splitlines()
    for k, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return f"line {k + 1}:\n mine {x[:200]}\n ref  {y[:200]}"
    return f"{len(a)} lines against {len(b)}"


# --- the reference cases -------------------------------------------------------------------


def test_export_matches_reference(case, tmp_path, capsys):
    out = tmp_path / "musen"
    assert main(["export-musen", str(case / "agglomerate"), "--out", str(out), *_direction_args(case)]) == 0
    ref = case / "musen"
    scene = (out / "scene.txt").read_text()
    ref_scene = gzip.open(ref / "scene.txt.gz", "rt", encoding="utf-8").read()
    assert scene == ref_scene, _first_difference(scene, ref_scene)
    # The reference names its folder {CASE}; this export names it "." (CMUSEN runs in it).
    ref_script = (ref / "script.txt").read_text().replace("{CASE}", ".")
    assert (out / "script.txt").read_text() == ref_script
    assert (out / "bondmap.csv").read_text() == (ref / "bondmap.csv").read_text()
    meta = json.loads((case / "case.json").read_text())
    assert f"{meta['steps']} steps" in capsys.readouterr().out


def test_import_matches_reference(case, tmp_path):
    run = tmp_path / "run"
    args = ["import-musen", str(case / "musen"), "--agglomerate", str(case / "agglomerate"), "--out", str(run)]
    assert main([*args, *_direction_args(case)]) == 0
    assert (run / "force.csv").read_bytes() == (case / "run" / "force.csv").read_bytes()
    # broken_bonds.csv: the stored time,i,j (made before the failure modes); MUSEN's runs
    # record no mode, the regions are the agglomerate's
    made = (run / "broken_bonds.csv").read_text().splitlines()
    stored_rows = (case / "run" / "broken_bonds.csv").read_text().splitlines()
    assert stored_rows[0] == "time,i,j" and made[0] == ",".join(BROKEN_COLUMNS)
    assert [",".join(line.split(",")[:3]) for line in made[1:]] == stored_rows[1:]
    assert all(line.split(",")[3:6] == ["", "", ""] and "" not in line.split(",")[6:] for line in made[1:])
    analysed = analyze_run(run, plot=False)
    assert analysed.n_broken_normal is None and analysed.n_broken_shear_at_peak is None
    assert analysed.n_broken_core_core + analysed.n_broken_core_shell + analysed.n_broken_shell_shell == \
        analysed.n_broken_bonds
    stored = json.loads((case / "run" / "breakage.json").read_text())
    # (the stored breakage.json predates the counts of the failure modes)
    result = {key: value for key, value in analysed.to_dict().items() if key in stored}
    if result != stored:
        # The stored breakage.json predates the criterion's holding a largest fragment of
        # exactly 90 % (fragments.largest_within; the float sums round it a few ulps above
        # 0.9): where a case reaches that share before the stored breakage, it breaks there.
        assert result["broken"] and stored["broken"]
        assert result["largest_fragment_fraction"] == pytest.approx(0.9, rel=1e-12)
        assert result["deformation_at_breakage"] < stored["deformation_at_breakage"]
        assert result["n_fragments"] >= 2 and result["breakage_force"] <= stored["breakage_force"]
    record = json.loads((run / "run.json").read_text())
    assert record["engine"] == "musen" and record["status"] == "ok"
    assert record["musen"]["steps"] == json.loads((case / "case.json").read_text())["steps"]


# --- a small agglomerate and synthetic CMUSEN outputs ---------------------------------------

FAST = SimulationSettings().replace("compression", speed=1.0, max_deformation=0.2)
BREAK_FRACTION = 0.4  # of the run's end time, when the bonds across z = 0 break


def _musen_time(t: float) -> str:
    """A time as MUSEN prints it (C++ stream default: 6 significant digits)."""
    return f"{t:g}"


def musen_loop(timestep: float, saving_step: float, end_time: float) -> list[tuple[int, float]]:
    """(step, time) of every state CMUSEN saves, by its own time loop
    (``CBaseSimulator::StartSimulation`` and ``PreCalculationStep``): a prediction step that
    does not advance the time, then the time step added to a running sum after each step
    until the sum reaches END_TIME; a state is saved before a step when
    |t - t_last| + 0.1 dt > the saving step, and once more at the end."""
    saved, current, last, step, prediction = [], 0.0, 0.0, 0, True
    while True:
        if abs(current - last) + 0.1 * timestep > saving_step:
            saved.append((step, current))
            last = current
        if prediction:
            prediction = False
        else:
            current += timestep
            step += 1
        if current >= end_time:
            break
    if not saved or saved[-1][0] != step:
        saved.append((step, current))
    return saved


def test_musen_loop_ends_after_n_or_n_plus_one_steps_and_the_import_follows(agg_dir, tmp_path):
    # MUSEN's running sum of the time step reaches END_TIME = N dt after N additions or one
    # more, depending on its rounding (issue 24: every CMUSEN run of a 2.5-3 mm
    # agglomerate failed the import, which always expected N + 1). Platen speeds on both
    # sides; each synthetic run is written by MUSEN's loop and must import.
    kinds = {}
    for speed in (1.0, 2.5):  # 6,782 steps end at N, 2,713 at N + 1 (the sum's rounding)
        settings = FAST.replace("compression", speed=speed)
        job = render_musen(read_agglomerate(agg_dir), settings).meta["musen"]
        last = musen_loop(job["timestep"], job["saving_step"], job["end_time"])[-1][0]
        assert last in (job["steps"], job["steps"] + 1)
        if last - job["steps"] in kinds:
            continue
        kinds[last - job["steps"]] = speed
        folder = tmp_path / f"musen_{speed}"
        write_synthetic_outputs(folder, agg_dir, settings)
        record = import_musen(folder, agg_dir, tmp_path / f"run_{speed}", settings)
        assert record["steps_done"] == last
        force = pd.read_csv(tmp_path / f"run_{speed}" / "force.csv")
        assert force.time.iloc[-1] == pytest.approx(last * job["timestep"], rel=1e-12)
    assert set(kinds) == {0, 1}, kinds  # both roundings met


def test_reference_cases_end_where_musens_loop_ends(case):
    # The shared MUSEN runs (about 50,800 steps) end at N + 1: MUSEN's loop replayed says
    # so, and their monitors' last time is there.
    from wrapper.run.musen.outputs import read_monitor
    from wrapper.run.musen.scene import musen_end_step

    info = json.loads((case / "case.json").read_text())
    job = render_musen(read_agglomerate(case / "agglomerate"), SimulationSettings(), info["direction"]).meta["musen"]
    assert job["steps"] == info["steps"]
    end = musen_end_step(job["end_time"], job["timestep"])
    assert end == job["steps"] + 1 == musen_loop(job["timestep"], job["saving_step"], job["end_time"])[-1][0]
    last_time = read_monitor(case / "musen" / "force_top.csv").time[-1]
    assert last_time == pytest.approx(end * job["timestep"], rel=2e-6)


def crossing_bonds(agg, direction=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Bonds that cross the plane z = 0 of the compression frame."""
    meta = render_deck(agg, FAST, direction).meta
    z = agg.positions @ np.array(meta["rotation"])[2]
    return (z[agg.bonds[:, 0]] < 0) != (z[agg.bonds[:, 1]] < 0)


def write_synthetic_outputs(folder: Path, agg_dir: Path, settings=FAST, direction=(0.0, 0.0, 1.0)) -> dict:
    """What CMUSEN would write for the export of ``agg_dir``: a load rising linearly to the
    break of every bond across z = 0, then falling; those bonds' activity ends there."""
    agg = read_agglomerate(agg_dir)
    musen = render_musen(agg, settings, direction)
    job = musen.meta["musen"]
    dt = job["timestep"]
    saved = musen_loop(dt, job["saving_step"], job["end_time"])
    steps, times = [s for s, _ in saved], [t for _, t in saved]
    t_break = BREAK_FRACTION * job["end_time"]
    force = [2e3 * t if t < t_break else 10.0 for t in times]
    folder.mkdir(parents=True, exist_ok=True)
    for name, sign in (("force_top.csv", 1.0), ("force_bottom.csv", -1.0)):
        rows = ["Time[s]; X[N]; Y[N]; Z[N]; Total[N] "]
        rows += [f"{_musen_time(t)}; 0; 0; {sign * f:g}; {abs(f):g}" for t, f in zip(times, force)]
        (folder / name).write_text("\n".join(rows) + "\n")
    crossing = crossing_bonds(agg, direction)
    n = agg.n_particles
    lines = []
    for k, ((i, j), rb, length) in enumerate(zip(agg.bonds, agg.bond_radii, agg.bond_lengths)):
        end = _musen_time(t_break) if crossing[k] else "1e+300"
        lines.append(f"0 {n + k} 1 9 5 {i} {j} {2 * rb:.28g} {length:.28g} 24 0 {end} "
                     f"2 {_musen_time(times[-2])} 2 {_musen_time(times[-1])} ")
    (folder / "final_bonds.txt").write_text("\n".join(lines) + "\n")
    (folder / "bondmap.csv").write_text(musen.bondmap)
    return {"steps": steps, "force": force, "t_break": t_break, "crossing": crossing, "timestep": dt}


def test_synthetic_outputs_import_and_analyse(agg_dir, tmp_path):
    musen_dir = tmp_path / "musen"
    made = write_synthetic_outputs(musen_dir, agg_dir)
    run = tmp_path / "run"
    record = import_musen(musen_dir, agg_dir, run, FAST)
    dt, steps = made["timestep"], made["steps"]
    force = pd.read_csv(run / "force.csv")
    # A first row at t = 0, then one per monitor row, at whole time steps.
    np.testing.assert_array_equal(force.time, np.array([0] + steps) * dt)
    np.testing.assert_allclose(force.force_top, [0.0] + [float(f"{f:g}") for f in made["force"]])
    np.testing.assert_array_equal(force.force_bottom, force.force_top)  # -Z of the lower platen
    np.testing.assert_array_equal(force.displacement, FAST.compression.speed * force.time)
    height = record["deck"]["height"]
    np.testing.assert_array_equal(force.deformation, force.displacement / height)
    n_bonds, n_cross = len(made["crossing"]), int(made["crossing"].sum())
    # Bonds are intact while the sample's (printed) time lies before their t_end ...
    t_end = float(_musen_time(made["t_break"]))
    after = np.array([0.0] + [float(_musen_time(s * dt)) for s in steps]) >= t_end
    assert set(force.bonds_intact[~after]) == {n_bonds} and set(force.bonds_intact[after]) == {n_bonds - n_cross}
    # ... and break at the first step at or after it.
    broken = pd.read_csv(run / "broken_bonds.csv")
    agg = read_agglomerate(agg_dir)
    assert sorted(map(tuple, broken[["i", "j"]].to_numpy())) == sorted(map(tuple, agg.bonds[made["crossing"]]))
    break_step = math.ceil(t_end / dt)
    np.testing.assert_allclose(broken.time, break_step * dt, rtol=1e-12)
    # Two halves: broken at the first sample at or after the break step, with the peak
    # force of the rising load before it.
    result = analyze_run(run, plot=False)
    assert result.broken and result.n_fragments >= 2
    first = int(np.argmax(np.array([0] + steps) >= break_step))
    assert result.time_at_breakage == pytest.approx(force.time[first])
    assert result.breakage_force == pytest.approx(force.force_top[:first + 1].max())
    assert record["musen"]["n_broken_bonds"] == n_cross and record["engine"] == "musen"
    # Run folder files as a LAMMPS run leaves them: the raw files analyze reads.
    assert (run / "agglomerate.data").read_text() == render_deck(agg, FAST).data
    assert (run / "broken_bonds.txt").read_text().count("\n") == n_cross


def test_import_reads_gzipped_export_and_rotation(agg_dir, tmp_path):
    direction = (1.0, 0.0, 0.0)
    musen_dir = tmp_path / "musen"
    made = write_synthetic_outputs(musen_dir, agg_dir, direction=direction)
    text = (musen_dir / "final_bonds.txt").read_bytes()
    (musen_dir / "final_bonds.txt").unlink()
    (musen_dir / "final_bonds.txt.gz").write_bytes(gzip.compress(text))
    run = tmp_path / "run"
    import_musen(musen_dir, agg_dir, run, FAST, direction)
    assert len(pd.read_csv(run / "broken_bonds.csv")) == int(made["crossing"].sum())
    agg = read_agglomerate(agg_dir)
    assert (run / "agglomerate.data").read_text() == render_deck(agg, FAST, direction).data


def test_export_scene_holds_the_agglomerate(agg_dir):
    agg = read_agglomerate(agg_dir)
    direction = (0.3, -0.2, 0.9)
    musen = render_musen(agg, FAST, direction)
    meta = musen.meta["deck"]
    lines = musen.scene.splitlines()
    n, m = agg.n_particles, len(agg.bonds)
    rotated = agg.positions @ np.array(meta["rotation"]).T
    for k in (0, n - 1):
        t = lines[k].split()
        assert t[:4] == ["0", str(k), "1", "1"]
        assert float(t[5]) == agg.radii[k]
        np.testing.assert_array_equal([float(v) for v in t[t.index("12") + 1:t.index("12") + 4]], rotated[k])
    bond = lines[n + m - 1].split()
    assert bond[:7] == ["0", str(n + m - 1), "1", "9", "5", str(agg.bonds[-1, 0]), str(agg.bonds[-1, 1])]
    assert float(bond[7]) == 2 * agg.bond_radii[-1] and float(bond[8]) == agg.bond_lengths[-1]
    # The platens touch the lowest and the highest sphere; normals point at the agglomerate.
    z_low, z_high = (rotated[:, 2] - agg.radii).min(), (rotated[:, 2] + agg.radii).max()
    for line, z, up in ((lines[n + m], z_low, True), (lines[n + m + 1], z_high, False)):
        t = line.split()
        v1 = np.array([float(v) for v in t[t.index("12") + 1:t.index("12") + 4]])
        v3 = np.array([float(v) for v in t[t.index("16") + 1:t.index("16") + 4]])
        v2 = np.array([float(v) for v in t[t.index("31") + 1:t.index("31") + 4]])
        assert v1[2] == v2[2] == v3[2] == pytest.approx(z, abs=1e-15)
        assert (np.cross(v2 - v1, v3 - v1)[2] > 0) == up
    assert meta["z_bottom"] == z_low and meta["z_top"] == z_high
    job = musen.meta["musen"]
    assert job["end_time"] == job["steps"] * meta["timestep"]
    assert job["steps"] * meta["timestep"] * FAST.compression.speed >= 0.2 * meta["height"]
    assert f"SIMULATION_STEP {meta['timestep']!r}" in musen.script
    assert "GEOMETRY_MOTION_TIME Top 0 " in musen.script and " 0 0 -1.0 0 0 0 0 0 0" in musen.script


@pytest.mark.parametrize("path", ["a b", "x\ny", "", "dir/\r", "tab\there", "semi;colon"])
def test_script_paths_are_validated(path):
    with pytest.raises(ParameterError):
        script_path(path)


def test_script_with_absolute_folder(agg_dir):
    musen = render_musen(read_agglomerate(agg_dir), FAST)
    from wrapper.run.musen.scene import MusenTiming

    timing = MusenTiming(**musen.meta["musen"])
    text = script_text(timing, 1.0, "/data/run_1")
    assert "SOURCE_FILE /data/run_1/scene.txt" in text and "Top /data/run_1/force_top" in text
    assert text == musen.script.replace("./", "/data/run_1/")
    with pytest.raises(ParameterError):
        script_text(timing, 1.0, "/data/my run")


# --- CMUSEN -------------------------------------------------------------------------------


def test_run_musen_without_cmusen(agg_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(ParameterError, match="CMUSEN not found on PATH"):
        run_musen(tmp_path / "musen", agg_dir, tmp_path / "run", FAST)
    assert not (tmp_path / "musen").exists() and not (tmp_path / "run").exists()


FAKE_CMUSEN = """#!{python}
# A stand-in for CMUSEN: checks its command line and copies prepared outputs.
import os, shutil, sys
from pathlib import Path
assert sys.argv[1:] == ["-script=script.txt", "-threads=1"], sys.argv
script = Path("script.txt").read_text()
assert "SOURCE_FILE ./scene.txt" in script and Path("scene.txt").is_file()
print("Script name:    script.txt")
if os.environ.get("FAKE_CMUSEN_FAIL"):
    print("Error: The script file cannot be opened, contains errors, or has no jobs.")
    sys.exit(0)  # CMUSEN exits with 0 whatever happened
for name in ("force_top.csv", "force_bottom.csv", "final_bonds.txt"):
    shutil.copy(Path(os.environ["FAKE_CMUSEN_OUTPUTS"]) / name, name)
"""


@pytest.fixture
def fake_cmusen(agg_dir, tmp_path, monkeypatch):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    exe = bin_dir / "CMUSEN"
    exe.write_text(FAKE_CMUSEN.format(python=sys.executable))
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    canned = tmp_path / "canned"
    write_synthetic_outputs(canned, agg_dir)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}")
    monkeypatch.setenv("FAKE_CMUSEN_OUTPUTS", str(canned))
    return exe


def test_run_musen_with_a_stand_in(fake_cmusen, agg_dir, tmp_path):
    record = run_musen(tmp_path / "musen", agg_dir, tmp_path / "run", FAST)
    assert record["status"] == "ok" and record["musen"]["cmusen"] == str(fake_cmusen)
    assert "Script name" in (tmp_path / "musen" / "cmusen.log").read_text()
    assert analyze_run(tmp_path / "run", plot=False).broken


def test_run_musen_failure_is_recorded(fake_cmusen, agg_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("FAKE_CMUSEN_FAIL", "1")
    with pytest.raises(MusenError, match="without writing force_top.csv") as info:
        run_musen(tmp_path / "musen", agg_dir, tmp_path / "run", FAST)
    assert "cannot be opened" in info.value.log_tail
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["status"] == "failed" and "cannot be opened" in record["log_tail"]


def test_compress_engine_musen(fake_cmusen, agg_dir, tmp_path, capsys):
    """``compression.engine = "musen"``: compress() (and so a study's runs) go through CMUSEN,
    the run folder is the usual contract, MUSEN's own folder is kept beside it."""
    from wrapper.run.compress import compress

    settings = FAST.replace("compression", engine="musen")
    record = compress(agg_dir, tmp_path / "run", settings)
    assert record["engine"] == "musen" and record["status"] == "ok" and record["stopped_early"] is False
    assert record["steps_done"] > 0 and record["wall_time"] >= 0
    assert (tmp_path / "run.musen" / "scene.txt").is_file() and (tmp_path / "run" / "force.csv").is_file()
    assert analyze_run(tmp_path / "run", plot=False).broken
    config = tmp_path / "c.toml"
    config.write_text("[compression]\n" + "".join(f"{k} = {v!r}\n" for k, v in FAST.compression.to_dict().items()
                                                  if v is not None and not isinstance(v, bool) and k != "profile"))
    assert main(["compress", str(agg_dir), "--out", str(tmp_path / "cli"), "--engine", "musen",
                 "--config", str(config)]) == 0
    assert "steps" in capsys.readouterr().out
    assert json.loads((tmp_path / "cli" / "run.json").read_text())["engine"] == "musen"


def test_cmusen_command_line():
    assert cmusen_command("/opt/musen/CMUSEN", 4) == ["/opt/musen/CMUSEN", "-script=script.txt", "-threads=4"]


# --- the command line ---------------------------------------------------------------------


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("coreshell: error: ") and err.count("\n") == 1, err
    return err


def test_cli_export_then_import(agg_dir, tmp_path, capsys):
    musen_dir = tmp_path / "musen"
    assert main(["export-musen", str(agg_dir), "--out", str(musen_dir), "--speed", "1", "--max-deformation", "0.2"]) == 0
    assert sorted(p.name for p in musen_dir.iterdir()) == ["bondmap.csv", "scene.txt", "script.txt"]
    write_synthetic_outputs(tmp_path / "canned", agg_dir)
    for name in ("force_top.csv", "force_bottom.csv", "final_bonds.txt"):
        shutil.copy(tmp_path / "canned" / name, musen_dir / name)
    run = tmp_path / "run"
    args = ["import-musen", str(musen_dir), "--agglomerate", str(agg_dir), "--out", str(run)]
    assert main([*args, "--speed", "1", "--max-deformation", "0.2"]) == 0
    assert "broken bonds" in capsys.readouterr().out
    assert main(["analyze", str(run), "--no-plot"]) == 0
    # Other settings than the export's give times off MUSEN's step grid.
    assert main([*args, "--speed", "1", "--max-deformation", "0.2", "--timestep", "3.3e-8"]) == 2
    assert "no multiple of the time step" in _one_line_error(capsys)
    # Another direction gives another height, so the run would end at another step.
    assert main([*args, "--speed", "1", "--max-deformation", "0.2", "--direction", "1", "0", "0"]) == 2
    assert "not at step" in _one_line_error(capsys)


@pytest.mark.parametrize(
    "extra, config, message",
    [
        (["--direction", "0", "0", "0"], None, "zero vector"),
        (["--speed", "-1"], None, "speed must be > 0"),
        ([], "[compression]\nbogus = 1\n", "bogus"),
        ([], "[particle]\ndensity = 1\n", "particle"),
        (["--saving-step", "0"], None, "saving_step"),
    ],
)
def test_cli_export_bad_input(agg_dir, tmp_path, capsys, extra, config, message):
    if config is not None:
        (tmp_path / "sim.toml").write_text(config)
        extra = [*extra, "--config", str(tmp_path / "sim.toml")]
    out = tmp_path / "musen"
    assert main(["export-musen", str(agg_dir), "--out", str(out), *extra]) == 2
    assert message in _one_line_error(capsys)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == (["sim.toml"] if config else [])


def test_cli_export_missing_agglomerate(tmp_path, capsys):
    assert main(["export-musen", str(tmp_path / "nowhere"), "--out", str(tmp_path / "musen")]) == 2
    assert "does not exist" in _one_line_error(capsys)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "damage, message",
    [
        ("no_top", "force_top.csv is missing"),
        ("no_bonds", "final_bonds.txt is missing"),
        ("no_bondmap", "bondmap.csv is missing"),
        ("bad_header", "header must be"),
        ("short_bondmap", "does not match the agglomerate"),
        ("bad_line", "final_bonds.txt: line 1"),
        ("config", "bogus"),
    ],
)
def test_cli_import_bad_input(agg_dir, tmp_path, capsys, damage, message):
    musen_dir = tmp_path / "musen"
    write_synthetic_outputs(musen_dir, agg_dir)
    extra = ["--speed", "1", "--max-deformation", "0.2"]
    if damage == "no_top":
        (musen_dir / "force_top.csv").unlink()
    elif damage == "no_bonds":
        (musen_dir / "final_bonds.txt").unlink()
    elif damage == "no_bondmap":
        (musen_dir / "bondmap.csv").unlink()
    elif damage == "bad_header":
        text = (musen_dir / "force_bottom.csv").read_text()
        (musen_dir / "force_bottom.csv").write_text(text.replace("Z[N]", "Q[N]"))
    elif damage == "short_bondmap":
        lines = (musen_dir / "bondmap.csv").read_text().splitlines()
        (musen_dir / "bondmap.csv").write_text("\n".join(lines[:-1]) + "\n")
    elif damage == "bad_line":
        (musen_dir / "final_bonds.txt").write_text("garbage here\n")
    elif damage == "config":
        (tmp_path / "sim.toml").write_text("[compression]\nbogus = 1\n")
        extra += ["--config", str(tmp_path / "sim.toml")]
    run = tmp_path / "run"
    assert main(["import-musen", str(musen_dir), "--agglomerate", str(agg_dir), "--out", str(run), *extra]) == 2
    assert message in _one_line_error(capsys)
    assert not run.exists() and not list(tmp_path.glob(".run.*"))


def test_import_refuses_a_foreign_folder(agg_dir, tmp_path):
    musen_dir = tmp_path / "musen"
    write_synthetic_outputs(musen_dir, agg_dir)
    out = tmp_path / "run"
    out.mkdir()
    (out / "thesis.tex").write_text("keep me")
    with pytest.raises(ParameterError, match="already holds other files"):
        import_musen(musen_dir, agg_dir, out, FAST)
    with pytest.raises(DataError, match="does not exist"):
        import_musen(tmp_path / "none", agg_dir, tmp_path / "run2", FAST)


def test_cli_has_the_compress_option_names():
    from wrapper.cli import build_parser

    parser = build_parser()
    for command in (["export-musen", "A", "--out", "B"], ["import-musen", "M", "--agglomerate", "A", "--out", "B"]):
        args = parser.parse_args(command)
        for name in ("speed", "max_deformation", "timestep", "dump_every", "early_stop", "config",
                     "direction", "profile"):
            assert hasattr(args, name), name
        assert args.profile is None
    assert DEFAULT_SAVING_STEP == 4e-6


def test_sample_steps_follow_the_saving_schedule():
    """Where 6 printed digits no longer resolve a step (t > 0.01 s), the schedule does."""
    from wrapper.run.musen.outputs import sample_steps

    dt = 1.0952281441518095e-07
    true = np.append(np.arange(1, 40001) * 37, 40000 * 37 + 7)
    printed = np.array([float(_musen_time(s * dt)) for s in true])
    np.testing.assert_array_equal(sample_steps(printed, dt, Path("x"), end_step=int(true[-1])), true)
    assert (np.rint(printed / dt) != true).sum() > 10000
    with pytest.raises(DataError, match="no multiple of the time step"):
        sample_steps(printed[:100], 1.5 * dt, Path("x"))


def test_cli_export_profile(agg_dir, tmp_path, capsys):
    """A profile changes LAMMPS's bond model only: MUSEN's input stays the same."""
    for name, extra in (("plain", []), ("lammps", ["--profile", "lammps"])):
        assert main(["export-musen", str(agg_dir), "--out", str(tmp_path / name), *extra]) == 0
        assert (tmp_path / name / "scene.txt").read_text() == (tmp_path / "plain" / "scene.txt").read_text()
        assert (tmp_path / name / "script.txt").read_text() == (tmp_path / "plain" / "script.txt").read_text()
    with pytest.raises(SystemExit) as info:
        main(["export-musen", str(agg_dir), "--out", str(tmp_path / "x"), "--profile", "bogus"])
    assert info.value.code == 2 and "invalid choice" in _one_line_error(capsys)
    assert not (tmp_path / "x").exists()
