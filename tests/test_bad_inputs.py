"""Bad input, as a hostile new user gives it: each is refused with one clear line (exit code 2
from the CLI, a typed exception from the API) before anything is written.

* agglomerate folders: no spheres, coincident or deeply overlapping spheres, a bond listed
  twice, a sphere far outside the agglomerate;
* settings no deck can run: a time step above the stability limit or longer than the
  whole run, absurd impact velocities and platen speeds; a direction of 1e308 is fine;
* run folders `analyze` cannot trust: corrupt run.json, empty or non-finite force data,
  and unfinished runs or stage folders (analysed only with ``--partial``).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lammps_cases import four_spheres
from wrapper import generate_agglomerate
from wrapper.analysis.fragment_analysis import analyze_fragments
from wrapper.analysis.run_analysis import analyze_run
from wrapper.cli import main
from wrapper.deck.settings import SimulationSettings, unit_direction
from wrapper.errors import DataError, ParameterError
from wrapper.microstructure.io import DEEP_OVERLAP, FAR_OUTSIDE, read_agglomerate, write_agglomerate
from wrapper.microstructure.parameters import AgglomerateParameters
from wrapper.run.compress import compress
from wrapper.run.impact import impact
from wrapper.run.lammps.deck import render_deck, render_impact

QUICK_COMPRESSION = ["--max-deformation", "0.02", "--quiet"]
QUICK_IMPACT = ["--max-time", "5e-5", "--settle-time", "1e-5", "--quiet"]


@pytest.fixture(scope="module")
def agg_dir(tmp_path_factory):
    """Four bonded spheres (0.1 and 0.2 mm) in a 1 mm agglomerate, as `generate` writes them."""
    folder = tmp_path_factory.mktemp("agg") / "agg"
    write_agglomerate(four_spheres(), folder)
    return folder


@pytest.fixture(scope="module")
def runs(tmp_path_factory, agg_dir):
    """A finished compression and a finished impact of the four spheres (a second each)."""
    root = tmp_path_factory.mktemp("runs")
    assert main(["compress", str(agg_dir), "--out", str(root / "compression"), *QUICK_COMPRESSION]) == 0
    assert main(["impact", str(agg_dir), "--out", str(root / "impact"), *QUICK_IMPACT]) == 0
    return root


def _edited(agg_dir: Path, tmp_path: Path, *, particles=None, bonds=None) -> Path:
    """A copy of the agglomerate with particles.csv / bonds.csv lines changed by the
    functions given (list of lines -> list of lines)."""
    folder = tmp_path / "bad_agg"
    shutil.copytree(agg_dir, folder)
    for name, edit in (("particles.csv", particles), ("bonds.csv", bonds)):
        if edit is not None:
            lines = (folder / name).read_text().splitlines()
            (folder / name).write_text("\n".join(edit(lines)) + "\n")
    return folder


def _move(sphere: int, x: float, y: float, z: float):
    def edit(lines):
        parts = lines[sphere + 1].split(",")
        lines[sphere + 1] = ",".join([parts[0], *(repr(float(v)) for v in (x, y, z)), *parts[4:]])
        return lines
    return edit


def _one_line_error(capsys) -> str:
    captured = capsys.readouterr()
    assert captured.err.startswith("coreshell: error: ") and captured.err.count("\n") == 1, captured.err
    assert "Traceback" not in captured.err
    return captured.err


def _nothing_written(tmp_path: Path, out: Path) -> None:
    assert not out.exists()
    assert not list(out.parent.glob(f".{out.name}.*")), list(out.parent.iterdir())


# ------------------------------------------------------------------ agglomerate folders
S0 = four_spheres().positions[0]  # sphere 0: radius 0.2 mm; sphere 1: 0.1 mm

BAD_AGGLOMERATES = {
    "coincident": (dict(particles=_move(1, *S0)), "spheres 0 and 1 sit at the same position"),
    # Overlap 0.6 of the smaller radius (0.1 mm): centre distance 0.3 - 0.06 mm.
    "deep overlap": (dict(particles=_move(1, S0[0] + 0.24e-3, S0[1], S0[2])),
                     "spheres 0 and 1 overlap by 6e-05 m, more than 0.5 x the smaller radius (0.0001 m)"),
    "header only": (dict(particles=lambda lines: lines[:1], bonds=lambda lines: lines[:1]),
                    "particles.csv holds no spheres (only its header)"),
    "far away": (dict(particles=_move(3, 10.0, 0.0, 0.0)),
                 "sphere 3 lies 10 m from the agglomerate's centre, beyond 1.5 x its radius (0.001 m)"),
    "bond twice": (dict(bonds=lambda lines: lines + [lines[2]]), "the bond 1-2 is listed twice (lines 3 and 5)"),
    "bond both ways": (dict(bonds=lambda lines: lines + ["1,0," + lines[1].split(",", 2)[2]]),
                       "the bond 0-1 is listed twice (lines 2 and 5)"),
}


@pytest.mark.parametrize("case", list(BAD_AGGLOMERATES))
def test_bad_agglomerate_is_refused_by_the_api(case, agg_dir, tmp_path):
    edits, message = BAD_AGGLOMERATES[case]
    folder = _edited(agg_dir, tmp_path, **edits)
    with pytest.raises(DataError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_agglomerate(folder)
    with pytest.raises(DataError):
        compress(folder, tmp_path / "run", progress=False)
    with pytest.raises(DataError):
        impact(folder, tmp_path / "run", progress=False)
    _nothing_written(tmp_path, tmp_path / "run")


@pytest.mark.parametrize("command", ["compress", "impact"])
@pytest.mark.parametrize("case", ["coincident", "header only", "far away", "bond both ways"])
def test_bad_agglomerate_is_one_line_and_exit_2(case, command, agg_dir, tmp_path, capsys):
    edits, message = BAD_AGGLOMERATES[case]
    folder = _edited(agg_dir, tmp_path, **edits)
    out = tmp_path / "run"
    assert main([command, str(folder), "--out", str(out), "--quiet"]) == 2
    assert message in _one_line_error(capsys)
    _nothing_written(tmp_path, out)


def test_touching_and_slightly_overlapping_spheres_are_accepted(agg_dir, tmp_path):
    # Overlap 0.3 of the smaller radius: within the bound.
    folder = _edited(agg_dir, tmp_path, particles=_move(1, S0[0] + 0.27e-3, S0[1], S0[2]))
    assert read_agglomerate(folder).n_particles == 4


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_generated_agglomerates_stay_far_within_the_bounds(seed, tmp_path):
    """The generator's packings have no overlap and no sphere beyond the radius, so the
    bounds (overlap 0.5 of the smaller radius; 1.5 radii plus the largest sphere) leave a
    wide margin: a generated folder always reads back."""
    params = AgglomerateParameters(radius=1e-3, r_large=0.16e-3, r_small=0.08e-3, core_mixing=0.3)
    agg = generate_agglomerate(params, seed)
    write_agglomerate(agg, tmp_path / "agg")
    back = read_agglomerate(tmp_path / "agg")
    assert np.array_equal(back.positions, agg.positions) and np.array_equal(back.bonds, agg.bonds)
    x, r = agg.positions, agg.radii
    pairs = cKDTree(x).query_pairs(2 * r.max(), output_type="ndarray")
    overlap = r[pairs[:, 0]] + r[pairs[:, 1]] - np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    assert np.max(overlap / np.minimum(r[pairs[:, 0]], r[pairs[:, 1]])) < 0.01 * DEEP_OVERLAP
    assert np.max(np.linalg.norm(x, axis=1) + r) <= 1.001 * agg.radius < FAR_OUTSIDE * agg.radius


# ------------------------------------------------------------------ settings no deck can run
def _limit(meta) -> float:
    return min(meta["timestep_rayleigh"], meta["timestep_bonds"])


def test_timestep_above_the_stability_limit_is_refused_at_render():
    agg = four_spheres()
    meta = render_deck(agg).meta
    limit = _limit(meta)
    assert meta["timestep_auto"] == pytest.approx(0.4 * limit)
    assert render_deck(agg, SimulationSettings().replace("compression", timestep=limit)).meta["timestep"] == limit
    with pytest.raises(ParameterError, match=f"above the stability limit {limit:.3g} s"):
        render_deck(agg, SimulationSettings().replace("compression", timestep=1.01 * limit))
    imeta = render_impact(agg).meta
    assert _limit(imeta) == limit
    render_impact(agg, SimulationSettings().replace("impact", timestep=limit))
    with pytest.raises(ParameterError, match=f"above the stability limit {limit:.3g} s"):
        render_impact(agg, SimulationSettings().replace("impact", timestep=1.01 * limit))


def test_speed_bounds_at_render():
    agg = four_spheres()
    assert render_impact(agg, SimulationSettings().replace("impact", velocity=1000.0)).meta["velocity"] == 1000.0
    with pytest.raises(ParameterError, match="impact velocity 1001 m/s is above the 1000 m/s"):
        render_impact(agg, SimulationSettings().replace("impact", velocity=1001.0))
    assert render_deck(agg, SimulationSettings().replace("compression", speed=100.0)).meta["speed"] == 100.0
    with pytest.raises(ParameterError, match="platen speed 101 m/s is above the 100 m/s"):
        render_deck(agg, SimulationSettings().replace("compression", speed=101.0))


def test_fewer_than_ten_steps_are_refused_by_the_api(agg_dir, tmp_path):
    short = SimulationSettings.from_mapping(
        {"impact": {"timestep": 4e-8, "max_time": 2e-7, "settle_time": 1e-7, "sample_time": 1e-8}})
    with pytest.raises(ParameterError, match="max_time 2e-07 s is 5 time steps of 4e-08 s, fewer than 10"):
        impact(agg_dir, tmp_path / "run", short, progress=False)
    quick = SimulationSettings().replace("compression", speed=50.0, max_deformation=0.002, sample_deformation=1e-4)
    with pytest.raises(ParameterError, match="the compression would last .* fewer than 10"):
        compress(agg_dir, tmp_path / "run", quick, progress=False)
    _nothing_written(tmp_path, tmp_path / "run")


BAD_SETTINGS = {
    "compress timestep": (["compress", "--timestep", "4e-7"], "timestep 4e-07 s is above the stability limit"),
    "impact timestep": (["impact", "--timestep", "4e-7"], "timestep 4e-07 s is above the stability limit"),
    "impact velocity": (["impact", "--velocity", "1e30"], "impact velocity 1e+30 m/s is above the 1000 m/s"),
    "platen speed": (["compress", "--speed", "1e30"], "platen speed 1e+30 m/s is above the 100 m/s"),
    "compression too short": (["compress", "--speed", "99", "--max-deformation", "0.001"],
                              "fewer than 10: give a shorter timestep"),
    # A direction of 1e308 is a direction: the run gets as far as the velocity check.
    "huge direction": (["impact", "--direction", "1e308", "0", "0", "--velocity", "2e3"], "impact velocity 2000"),
}


@pytest.mark.parametrize("case", list(BAD_SETTINGS))
def test_bad_settings_are_one_line_and_exit_2(case, agg_dir, tmp_path, capsys):
    (command, *args), message = BAD_SETTINGS[case]
    out = tmp_path / "run"
    assert main([command, str(agg_dir), "--out", str(out), "--quiet", *args]) == 2
    assert message in _one_line_error(capsys)
    _nothing_written(tmp_path, out)


def test_impact_longer_step_than_max_time_from_a_config(agg_dir, tmp_path, capsys):
    config = tmp_path / "short.toml"
    config.write_text("[impact]\nmax_time = 5e-7\nsettle_time = 1e-7\nsample_time = 1e-8\ntimestep = 1e-7\n")
    out = tmp_path / "run"
    assert main(["impact", str(agg_dir), "--out", str(out), "--config", str(config), "--quiet"]) == 2
    assert "max_time 5e-07 s is 5 time steps of 1e-07 s, fewer than 10" in _one_line_error(capsys)
    _nothing_written(tmp_path, out)


@pytest.mark.parametrize("direction, unit", [
    ((1e308, 0, 0), (1.0, 0.0, 0.0)),
    ((-1e308, 0, 0), (-1.0, 0.0, 0.0)),
    ((1e308, 1e308, 0), (2**-0.5, 2**-0.5, 0.0)),
    ((0, 0, 5e-324), (0.0, 0.0, 1.0)),
    ((1e-200, -1e-200, 0), (2**-0.5, -(2**-0.5), 0.0)),
])
def test_huge_and_tiny_directions_are_normalised(direction, unit):
    assert unit_direction(direction) == pytest.approx(unit, abs=1e-15)
    assert render_deck(four_spheres(), direction=direction).meta["direction"] == pytest.approx(list(unit), abs=1e-15)


@pytest.mark.parametrize("direction, message", [
    ((0, 0, 0), "zero vector"), ((0.0, -0.0, 0.0), "zero vector"),
    ((float("nan"), 0, 0), "finite"), ((float("inf"), 0, 0), "finite"),
])
def test_zero_and_non_finite_directions_are_still_refused(direction, message):
    with pytest.raises(ParameterError, match=message):
        unit_direction(direction)


# ------------------------------------------------------------------ run folders analyze cannot trust
def _copy(runs: Path, which: str, tmp_path: Path, name: str = "run") -> Path:
    run = tmp_path / name
    shutil.copytree(runs / which, run)
    return run


def _listing(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _replace_field(path: Path, line: int, column: int, value: str, sep: str) -> None:
    lines = path.read_text().splitlines()
    parts = lines[line - 1].split(sep)
    parts[column] = value
    lines[line - 1] = sep.join(parts)
    path.write_text("\n".join(lines) + "\n")


def _first_data_line(path: Path) -> int:
    return next(k for k, line in enumerate(path.read_text().splitlines(), 1) if line.strip() and line[0] != "#")


CORRUPT = {
    "empty run.json": ("compression", lambda r: (r / "run.json").write_text(""), "run.json is corrupt: empty"),
    "truncated run.json": ("compression", lambda r: (r / "run.json").write_text((r / "run.json").read_text()[:120]),
                           "run.json is corrupt: not valid JSON"),
    "run.json a list": ("impact", lambda r: (r / "run.json").write_text("[1, 2]\n"),
                        "run.json is corrupt: a JSON object was expected, got list"),
    "header-only force.csv": ("compression",
                              lambda r: (r / "force.csv").write_text((r / "force.csv").read_text().splitlines()[0]),
                              "force.csv holds no sample (only its header)"),
    "empty force.txt": ("compression", lambda r: (r / "force.txt").write_text(""), "force.txt holds no sample"),
    "NaN in force.txt": ("compression",
                         lambda r: _replace_field(r / "force.txt", _first_data_line(r / "force.txt") + 3, 4, "nan", " "),
                         "holds a non-finite number: force_top = nan"),
    "inf in force.csv": ("compression", lambda r: _replace_field(r / "force.csv", 4, 5, "-inf", ","),
                         "force.csv: line 4 (time "),
    "header-only impact.csv": ("impact",
                               lambda r: (r / "impact.csv").write_text("time,force_target,target_contacts,"
                                                                       "kinetic_energy,rotational_energy,bonds_intact\n"),
                               "impact.csv holds no sample (only its header)"),
    "NaN in final_state.csv": ("impact", lambda r: _replace_field(r / "final_state.csv", 3, 6, "nan", ","),
                               "final_state.csv: line 3 holds a non-finite number: vx = nan"),
}


@pytest.mark.parametrize("case", list(CORRUPT))
def test_corrupt_run_files_are_one_line_and_nothing_is_written(case, runs, tmp_path, capsys):
    which, corrupt, message = CORRUPT[case]
    run = _copy(runs, which, tmp_path)
    corrupt(run)
    before = _listing(run)
    assert main(["analyze", str(run)]) == 2
    assert message in _one_line_error(capsys)
    assert _listing(run) == before  # no breakage.json, fragments.json or picture
    with pytest.raises(DataError):
        (analyze_fragments if which == "impact" else analyze_run)(run)
    assert _listing(run) == before


def _set_status(run: Path, status: str) -> None:
    record = json.loads((run / "run.json").read_text())
    record["status"] = status
    (run / "run.json").write_text(json.dumps(record))


@pytest.mark.parametrize("which, status", [("compression", "running"), ("compression", "failed"),
                                           ("impact", "interrupted"), ("impact", "running")])
def test_unfinished_run_needs_partial(which, status, runs, tmp_path, capsys):
    run = _copy(runs, which, tmp_path)
    _set_status(run, status)
    before = _listing(run)
    assert main(["analyze", str(run), "--no-plot"]) == 2
    err = _one_line_error(capsys)
    assert f"says status '{status}': the run did not finish" in err and "--partial" in err
    assert _listing(run) == before
    assert main(["analyze", str(run), "--no-plot", "--partial"]) == 0
    assert "(partial: the run did not finish)" in capsys.readouterr().out
    assert json.loads((run / "fragments.json").read_text())["partial"] is True
    if which == "compression":
        assert json.loads((run / "breakage.json").read_text())["partial"] is True


def test_unfinished_run_needs_partial_in_the_api(runs, tmp_path):
    run = _copy(runs, "compression", tmp_path)
    _set_status(run, "failed")
    with pytest.raises(DataError, match="status 'failed'"):
        analyze_run(run, plot=False)
    with pytest.raises(DataError, match="status 'failed'"):
        analyze_fragments(run, plot=False)
    assert not (run / "breakage.json").exists()
    analyze_run(run, plot=False, partial=True)
    assert json.loads((run / "breakage.json").read_text())["partial"] is True
    assert analyze_fragments(run, plot=False, partial=True)["partial"] is True


def test_stage_folder_of_a_killed_run_needs_partial(runs, tmp_path, capsys):
    # A compress killed in LAMMPS: the stage holds the deck's own files, no run.json or CSVs.
    stage = _copy(runs, "compression", tmp_path, ".run.k2j4h5g6.tmp")
    for name in ("run.json", "force.csv", "broken_bonds.csv"):
        (stage / name).unlink()
    before = _listing(stage)
    assert main(["analyze", str(stage), "--no-plot"]) == 2
    assert "is the stage folder of a run" in _one_line_error(capsys)
    assert _listing(stage) == before
    with pytest.raises(DataError, match="stage folder"):
        analyze_run(stage, plot=False)
    assert main(["analyze", str(stage), "--no-plot", "--partial"]) == 0
    assert json.loads((stage / "breakage.json").read_text())["partial"] is True


def test_finished_and_kept_deck_runs_are_analysed_as_before(runs, tmp_path, capsys):
    run = _copy(runs, "compression", tmp_path)
    assert main(["analyze", str(run), "--no-plot"]) == 0
    assert "partial" not in capsys.readouterr().out
    assert "partial" not in json.loads((run / "breakage.json").read_text())
    assert "partial" not in json.loads((run / "fragments.json").read_text())
    # --partial on a finished run changes nothing.
    assert main(["analyze", str(run), "--no-plot", "--partial"]) == 0
    assert "partial" not in json.loads((run / "breakage.json").read_text())
    kept = _copy(runs, "compression", tmp_path, "kept")  # a deck run by plain lmp: no run.json
    for name in ("run.json", "force.csv", "broken_bonds.csv"):
        (kept / name).unlink()
    assert main(["analyze", str(kept), "--no-plot"]) == 0
    assert "partial" not in json.loads((kept / "breakage.json").read_text())
