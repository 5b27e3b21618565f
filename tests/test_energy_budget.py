"""The energy budget of every run (issue 32, item 3): the broken bonds' energy in the
compiled bond, energy.txt/energy.csv of compressions and impacts, its closure, and what
`coreshell analyze` and the study tables make of it.

The single-bond cases hold three bonds of two glass spheres each along x, pulled apart
by ``fix move`` (the lower id still): the distance at step n is L0 + v n dt, a pure
stretch, so a bond's stored energy at its breaking step is (1/2) E A / L0 (r - L0)^2.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lammps_cases import PLUGIN_HEAD, bpm_data, plugin_folder
from wrapper.cli import main
from wrapper.deck.settings import SimulationSettings
from wrapper.errors import DataError
from wrapper.run import compress, impact
from wrapper.run.energy import (BUDGET_COLUMNS, COMPRESSION_COLUMNS, ENERGY_CSV, ENERGY_RAW, SINKS, energy_budget,
                                read_energy_csv, read_energy_raw)
from wrapper.run.lammps.loader import lmp_executable, mpiexec_executable

E, G, D, L0 = 4e8, 1.5e8, 2e-4, 5e-4
A = math.pi * D**2 / 4
DT = 1e-8
SIGMA = 5e7  # Pa: a bond breaks at the stretch SIGMA L0 / E = 62.5 um
#: The three bonds: (x of the still sphere [m], y [m], speed of the pulled one [m/s]); the
#: third lies across x = 0, where two ranks split the box.
BONDS = ((-5e-3, 0.0, 10.0), (5e-3, 0.0, 20.0), (-L0 / 2, 3e-3, 15.0))


def _pulled_deck(folder: Path, steps: int, *, restart: str = "") -> None:
    atoms, bonds = [], []
    for x, y, _ in BONDS:
        atoms += [(5e-4, x, y, 0.0), (5e-4, x + L0, y, 0.0)]
        bonds.append((len(atoms) - 1, len(atoms)))
    plugin_folder(folder, "pulled.data", bpm_data(atoms, bonds))
    moves = "".join(f"group m{k} id {2 * k + 2}\nfix move{k} m{k} move linear {v!r} 0 0\n"
                    for k, (_, _, v) in enumerate(BONDS))
    (folder / "in.pulled").write_text(
        PLUGIN_HEAD + "read_data pulled.data\n"
        f"bond_style musen/elastic store/local brk 1\nbond_coeff 1 {E!r} {G!r} {D!r} {L0!r} {SIGMA!r} {SIGMA!r}\n"
        f"pair_style zero 1e-3\npair_coeff * *\ntimestep {DT!r}\n{moves}"
        "dump brk all local 1 broken_bonds.txt f_brk[1] f_brk[2] f_brk[3]\ndump_modify brk header no\n"
        'fix energy all print 1 "$(step) $(f_brk:%.17g) $(ebond:%.17g)" file energy.txt screen no\n'
        f"thermo {steps}\nrun {steps}\n{restart}")


def _run(folder: Path, deck: str, ranks: int = 1) -> None:
    cmd = [lmp_executable(), "-in", deck, "-log", "none"]
    if ranks > 1:
        cmd = [mpiexec_executable(), "-n", str(ranks), *cmd]
    out = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, (out.stdout + out.stderr)[-3000:]


def _expected(rows) -> dict[int, float]:
    """The stored energy of each broken bond at its breaking step, in the bond's own
    arithmetic: the ends fix move placed, r = |x_L - x_R|, (1/2) (E A / L0) (r - L0)^2."""
    energy = {}
    for step, id1, _ in rows:
        x, _, v = BONDS[(int(id1) - 1) // 2]
        r = math.sqrt((x - ((x + L0) + v * (int(step) * DT))) ** 2)
        energy[int(step)] = energy.get(int(step), 0.0) + 0.5 * (E * A / L0) * (r - L0) * (r - L0)
    return energy


def _records(folder: Path):
    rows = [[float(v) for v in line.split()] for line in (folder / "broken_bonds.txt").read_text().splitlines()
            if line.strip()]
    energy = np.loadtxt(folder / "energy.txt", comments="#", ndmin=2)
    return rows, energy


@pytest.mark.parametrize("ranks", [1, 2])
def test_broken_bonds_carry_away_their_stored_energy(tmp_path, ranks):
    _pulled_deck(tmp_path, 800)
    _run(tmp_path, "in.pulled", ranks)
    rows, energy = _records(tmp_path)
    assert sorted((int(a), int(b)) for _, a, b in rows) == [(1, 2), (3, 4), (5, 6)]  # each once over the ranks
    expected = _expected(rows)
    steps, broken, ebond = energy[:, 0].astype(int), energy[:, 1], energy[:, 2]
    total = 0.0
    for n in range(len(steps)):
        total += expected.get(int(steps[n]), 0.0)
        # f_brk is the sum of the broken bonds' energies at their breaks, from that step on
        assert broken[n] == pytest.approx(total, rel=1e-12, abs=0.0), f"step {steps[n]}"
    assert total == pytest.approx(3 * 0.5 * A * L0 * SIGMA**2 / E, rel=0.01)  # each at its strength
    # ebond holds the intact bonds only: nothing once all three broke
    assert ebond[-1] == 0.0 and ebond[int(np.searchsorted(steps, min(expected))) - 1] > 0


def test_a_restart_file_carries_the_broken_bonds_energy(tmp_path):
    # Two of the three bonds broken by step 500 (at 313 and 417), the third at 625: the run
    # continued from a restart file adds it to the sum it read.
    _pulled_deck(tmp_path, 500, restart="write_restart r.restart\n")
    _run(tmp_path, "in.pulled")
    rows, first = _records(tmp_path)
    assert len(rows) == 2 and first[-1, 1] > 0
    moves = "".join(f"fix move{k} m{k} move linear {v!r} 0 0\n" for k, (_, _, v) in enumerate(BONDS))
    (tmp_path / "in.second").write_text(
        PLUGIN_HEAD + "read_restart r.restart\npair_style zero 1e-3\npair_coeff * *\n" + moves
        + 'run 0\nfix energy all print 1 "$(step) $(f_brk:%.17g)" file energy2.txt screen no\nrun 300\n')
    _run(tmp_path, "in.second")
    second = np.loadtxt(tmp_path / "energy2.txt", comments="#", ndmin=2)
    assert second[0, 0] == 500 and second[0, 1] == first[-1, 1]  # to the bit
    _pulled_deck(tmp_path / "full", 800)
    _run(tmp_path / "full", "in.pulled")
    _, full = _records(tmp_path / "full")
    assert second[-1, 0] == full[-1, 0] == 800
    assert second[-1, 1] == pytest.approx(full[-1, 1], rel=1e-15)


# ------------------------------------------------------------------ runs of the tool

FAST = {"compression": {"speed": 1.0, "max_deformation": 0.2}}
QUICK = {"impact": {"velocity": 10.0, "max_time": 2e-4, "settle_time": 2e-5, "sample_time": 1e-6}}
NO_ROLLING = {"contact": {"rolling_friction": 0.0}}


def _settings(*tables) -> SimulationSettings:
    mapping: dict = {}
    for table in tables:
        for section, values in table.items():
            mapping.setdefault(section, {}).update(values)
    return SimulationSettings.from_mapping(mapping)


@pytest.fixture(scope="module")
def runs(agg_dir):
    """Compressions of one agglomerate: the default model, without rolling resistance, with
    the time step / 8, and the profiles granular and lammps."""
    out = {}
    for name, settings in (("default", _settings(FAST)), ("no_rolling", _settings(FAST, NO_ROLLING)),
                           ("small_dt", _settings(FAST, {"compression": {"timestep_factor": 0.05}})),
                           ("granular", SimulationSettings.from_mapping({**FAST, "profile": "granular"})),
                           ("lammps", SimulationSettings.from_mapping({**FAST, "profile": "lammps"}))):
        out[name] = agg_dir.parent / name
        compress(agg_dir, out[name], settings, progress=False)
    return out


@pytest.fixture(scope="module")
def impacts(agg_dir):
    out = {}
    for name, tables in (("default", [QUICK]), ("no_rolling", [QUICK, NO_ROLLING])):
        out[name] = agg_dir.parent / f"impact_{name}"
        impact(agg_dir, out[name], _settings(*tables), (0.0, 0.0, -1.0), progress=False)
    return out


def _past_one_percent(run_dir: Path) -> tuple[float, pd.DataFrame]:
    """The largest |residual| / platen work past 1 % deformation, and energy.csv."""
    table = pd.read_csv(run_dir / ENERGY_CSV)
    past = table[table.deformation > 0.01]
    return float((past.residual.abs() / past.platen_work).max()), table


def _past_first_contact(run_dir: Path) -> float:
    table = pd.read_csv(run_dir / ENERGY_CSV)
    load = pd.read_csv(run_dir / "impact.csv")
    past = table[table.time >= load.time[load.target_contacts > 0].min()]
    return float((past.residual.abs() / past.platen_work).max())


def test_energy_csv_holds_the_budget_of_every_sample(runs):
    run = runs["default"]
    table = pd.read_csv(run / ENERGY_CSV)
    force = pd.read_csv(run / "force.csv")
    assert tuple(table.columns) == COMPRESSION_COLUMNS
    # one row per sample, at the force curve's times and deformations
    np.testing.assert_array_equal(table.time, force.time)
    np.testing.assert_array_equal(table.deformation, force.deformation)
    raw = read_energy_raw(run)
    t = raw.terms
    np.testing.assert_allclose(table.kinetic, t["kinetic_translation"] + t["kinetic_rotation"], rtol=1e-15)
    np.testing.assert_allclose(table.damping_tangential_sliding, t["damping_tangential"] + t["sliding"], rtol=1e-15)
    sinks = table[list(SINKS)].sum(axis=1)
    np.testing.assert_allclose(table.residual, table.platen_work - sinks, rtol=1e-12, atol=1e-12 * table.platen_work.max())
    # The platens do work only by pushing; the broken bonds' energy only grows.
    for name in ("platen_work", "broken_bond_energy"):
        assert (np.diff(table[name]) >= 0).all(), name
    # What is dissipated grows too, but the kicks' work of a force whose sign follows the
    # half-step velocity can give a little back within a sample (a rolling torque whose
    # sign lags the spin), and the tangential spring's account holds the spring's energy
    # as velocity Verlet tracks it (musen_ledger.h): decreases of at most 1e-5 of the work
    # (measured 5.8e-6).
    for name in ("damping_normal", "damping_tangential_sliding", "rolling"):
        assert np.diff(table[name]).min() >= -1e-5 * table.platen_work.max(), name
        assert table[name].iloc[-1] > table[name].iloc[len(table) // 2] > 0, name
    assert (table[["bond_elastic", "contact_elastic", "kinetic"]] >= 0).all().all()
    # The broken bonds' energy grows exactly where bonds break (the force curve's intact count drops).
    grows = np.diff(table.broken_bond_energy) > 0
    breaks = np.diff(force.bonds_intact) < 0
    np.testing.assert_array_equal(grows, breaks)
    # the platen work is the force times the platen's travel: the force curve's integral
    from wrapper.analysis.breakage import breakage_energy

    integral = breakage_energy(force.displacement.to_numpy(), force.force_top.to_numpy(), len(force) - 1)
    assert table.platen_work.iloc[-1] == pytest.approx(integral, rel=2e-3)


def test_default_model_budget_closes_within_one_percent(runs, impacts):
    # The test: |residual| <= 1 % of the platen work at every sample past 1 %
    # deformation (measured 0.55 %; 0.48 % without rolling resistance), and of the impact's
    # kinetic energy past the first contact (0.10 %, 0.10 %). The dissipation counted at the
    # kicks (musen_ledger.h); at the half-step velocities the rolling and tangential
    # damping sums came to ~2.3 times the platen work here.
    for name in ("default", "no_rolling"):
        worst, _ = _past_one_percent(runs[name])
        assert worst <= 0.01, name
    for name in ("default", "no_rolling"):
        assert _past_first_contact(impacts[name]) <= 0.01, name


def test_what_is_left_is_the_bonds_and_the_time_step(runs):
    # The residual left is small and of either sign: MUSEN's incremental bond springs
    # (not conservative, +0.1 to +0.6 % of the work: docs/compression.md) and velocity
    # Verlet's energy error; it does not grow with the run, and a time step / 8 keeps it
    # as small (measured 0.46 % and 0.41 % of the work at the end).
    for name in ("default", "small_dt"):
        _, table = _past_one_percent(runs[name])
        end = table.iloc[-1]
        assert abs(end.residual) < 0.01 * end.platen_work, name
    # the rolling torque chatters (its account here: 15 % of the work), yet it is counted
    # as the kicks do it: the same share at dt / 8 within a few per cent of the work
    default = pd.read_csv(runs["default"] / ENERGY_CSV).iloc[-1]
    small = pd.read_csv(runs["small_dt"] / ENERGY_CSV).iloc[-1]
    assert default["rolling"] / default.platen_work == pytest.approx(small["rolling"] / small.platen_work, abs=0.06)


def test_profiles_without_an_account_leave_the_terms_empty(runs):
    for name, missing in (("granular", ("contact_elastic", "damping_normal", "damping_tangential_sliding",
                                        "rolling")),
                          ("lammps", ("bond_elastic", "contact_elastic", "damping_normal",
                                      "damping_tangential_sliding", "rolling", "broken_bond_energy"))):
        table = pd.read_csv(runs[name] / ENERGY_CSV, keep_default_na=False)
        for column in missing:
            assert (table[column] == "").all(), (name, column)
        budget = read_energy_csv(runs[name])
        assert budget.missing == missing
        # the residual then holds all those terms: what the platens put in beyond the rest
        known = [c for c in SINKS if c not in missing]
        np.testing.assert_allclose(budget.residual, budget.platen_work - sum(getattr(budget, c) for c in known),
                                   rtol=1e-12, atol=1e-12 * budget.platen_work.max())
        assert budget.residual[-1] > 0.3 * budget.platen_work[-1], name  # the dissipation: a large share
        from wrapper.analysis.breakage import breakage_energy

        force = pd.read_csv(runs[name] / "force.csv")
        integral = breakage_energy(force.displacement.to_numpy(), force.force_top.to_numpy(), len(force) - 1)
        assert budget.platen_work[-1] == pytest.approx(integral, rel=2e-3)


def test_impact_budget_starts_from_the_kinetic_energy(impacts):
    run = impacts["default"]
    table = pd.read_csv(run / ENERGY_CSV)
    assert tuple(table.columns) == BUDGET_COLUMNS
    record = json.loads((run / "run.json").read_text())
    assert table.platen_work.iloc[0] == pytest.approx(record["deck"]["kinetic_energy"], rel=1e-12)
    assert (table.platen_work == table.platen_work.iloc[0]).all()  # the target does no work
    assert abs(table.residual.iloc[0]) < 1e-12 * table.platen_work.iloc[0]
    # the kinetic energy goes into dissipation: most of it, once the agglomerate has rebounded
    end = table.iloc[-1]
    assert end["damping_normal"] + end["damping_tangential_sliding"] + end["rolling"] > 0.3 * end["platen_work"]


def test_analyze_reports_the_budget_at_the_peak_and_at_breakage(runs, capsys):
    run = runs["default"]
    assert main(["analyze", str(run)]) == 0
    out = capsys.readouterr().out
    assert "energy budget at" in out and "rolling" in out and "residual" in out
    result = json.loads((run / "breakage.json").read_text())
    table = pd.read_csv(run / ENERGY_CSV)
    # at breakage (the end where, as here, the run did not break); at the peak only where broken
    k = len(table) - 1 if not result["broken"] else int(np.argmin(np.abs(table.time - result["time_at_breakage"])))
    assert result["budget_breakage_work"] == pytest.approx(table.platen_work[k], rel=1e-12)
    for term in (*SINKS, "residual"):
        share = result[f"budget_breakage_{term}_share"]
        assert share == pytest.approx(table[term][k] / table.platen_work[k], rel=1e-9)
        assert (result[f"budget_peak_{term}_share"] is None) == (not result["broken"])
    shares = sum(result[f"budget_breakage_{term}_share"] for term in (*SINKS, "residual"))
    assert shares == pytest.approx(1.0, rel=1e-9)
    assert (run / "energy.png").stat().st_size > 10_000


def test_analyze_of_a_profile_says_what_it_cannot_account(runs, capsys):
    assert main(["analyze", str(runs["granular"])]) == 0
    out = capsys.readouterr().out
    assert "contact elastic not reported" in out and "rolling not reported" in out
    result = json.loads((runs["granular"] / "breakage.json").read_text())
    assert result["budget_breakage_rolling_share"] is None and result["budget_breakage_kinetic_share"] >= 0


def test_a_folder_from_before_the_budget_still_analyses(runs, tmp_path):
    old = tmp_path / "old"
    shutil.copytree(runs["no_rolling"], old)
    for name in (ENERGY_RAW, ENERGY_CSV, "energy.png", "breakage.json"):
        (old / name).unlink(missing_ok=True)
    assert main(["analyze", str(old)]) == 0
    result = json.loads((old / "breakage.json").read_text())
    assert not any(key.startswith("budget_") for key in result)
    assert not (old / "energy.png").exists() and read_energy_csv(old) is None


def test_a_kept_deck_run_by_lmp_gets_its_energy_csv_from_analyze(runs, tmp_path):
    for name in ("in.compress", "agglomerate.data", "musen_plugin.so"):
        shutil.copy(runs["no_rolling"] / name, tmp_path / name)
    subprocess.run([lmp_executable(), "-in", "in.compress", "-log", "log.lammps", "-screen", "none"],
                   cwd=tmp_path, check=True)
    assert (tmp_path / ENERGY_RAW).read_text() == (runs["no_rolling"] / ENERGY_RAW).read_text()
    assert main(["analyze", str(tmp_path)]) == 0
    assert (tmp_path / ENERGY_CSV).read_text() == (runs["no_rolling"] / ENERGY_CSV).read_text()


def test_corrupt_energy_files_are_refused(runs, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(runs["no_rolling"], bad)
    text = (bad / ENERGY_RAW).read_text().splitlines()
    (bad / ENERGY_RAW).write_text("\n".join(text[:5] + [text[5].rsplit(" ", 1)[0] + " nan"] + text[6:]) + "\n")
    with pytest.raises(DataError, match="non-finite"):
        read_energy_raw(bad)
    (bad / ENERGY_RAW).write_text("\n".join(["# step time platen_work bogus"] + text[1:]) + "\n")
    with pytest.raises(DataError, match="unknown"):
        read_energy_raw(bad)
    lines = (bad / ENERGY_CSV).read_text().splitlines()
    (bad / ENERGY_CSV).write_text("\n".join(lines[:3] + [lines[3].replace(lines[3].split(",")[2], "", 1)]) + "\n")
    with pytest.raises(DataError, match="platen_work is empty"):
        read_energy_csv(bad)


def test_impact_analysis_and_tables_carry_the_budget(impacts, capsys):
    from wrapper.campaign.task import impact_summary

    run = impacts["default"]
    assert main(["analyze", str(run)]) == 0
    out = capsys.readouterr().out
    assert "energy budget at the peak load" in out and "energy budget at the end" in out
    fragments = json.loads((run / "fragments.json").read_text())
    table = pd.read_csv(run / ENERGY_CSV)
    assert fragments["budget_end_work"] == pytest.approx(table.platen_work.iloc[-1], rel=1e-12)
    assert fragments["budget_end_residual_share"] == pytest.approx(
        table.residual.iloc[-1] / table.platen_work.iloc[-1], rel=1e-9)
    assert impact_summary(fragments)["budget_end_rolling_share"] == fragments["budget_end_rolling_share"]
    assert (run / "energy.png").is_file()


def test_study_table_gains_the_shares_at_breakage(tmp_path):
    from lammps_cases import TINY_STUDY

    from wrapper.campaign.runner import run_study
    from wrapper.campaign.study import Study

    path = tmp_path / "tiny.toml"
    path.write_text(TINY_STUDY.format(max_deformation=0.05))
    run_study(Study.from_toml(path), tmp_path / "study", workers=1, progress=False)
    table = pd.read_csv(tmp_path / "study" / "results.csv")
    assert len(table) == 4 and (table.status == "ok").all()
    for term in (*SINKS, "residual"):
        column = f"budget_breakage_{term}_share"
        assert column in table and table[column].notna().all(), column
    assert (table.budget_breakage_work > 0).all()
    assert np.allclose(table[[f"budget_breakage_{t}_share" for t in (*SINKS, "residual")]].sum(axis=1), 1.0)


def test_reference_splits_the_residual_into_its_causes():
    # The reference's exact split (research/energy_split.py) of the first 2,000 steps of the
    # default model's compression (to 5.9 % deformation): the parts add up to the residual,
    # the rolling and tangential damping sums make it, and with their exact works (at the
    # full-step velocities) the budget closes within 1 %.
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "research"))
    import energy_split

    r = energy_split.run_split(energy_split.Case("short", "compression", 1, FAST, steps=2000))
    parts = r["parts_share"]
    assert sum(parts.values()) + r["boundary_share"] == pytest.approx(r["residual_share"], rel=1e-9)
    assert r["residual_share"] < -0.3
    assert parts["rolling"] + parts["tangential_damping"] == pytest.approx(r["residual_share"], rel=0.05)
    assert r["exact_share"]["rolling"] < 0.5 * r["accounted_share"]["rolling"]
    assert abs(r["proposed_residual_share"]) < 0.01 and r["proposed_max_residual_share"] < 0.01


def test_raw_energy_of_an_impact_needs_step_zero(impacts, tmp_path):
    raw = read_energy_raw(impacts["default"])
    late = type(raw)(step=raw.step[1:], time=raw.time[1:], terms={k: v[1:] for k, v in raw.terms.items()})
    with pytest.raises(DataError, match="step 0"):
        energy_budget(late, "impact")
