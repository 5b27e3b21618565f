"""Failure modes of broken bonds: the compiled bond records the criterion that broke each
bond and the two stresses of MUSEN's criteria at that step (fix MUSEN/BROKEN columns 4-6),
broken_bonds.csv carries them with the regions of the two spheres, and the analysis
counts broken bonds per mode and per region pair.

The single-bond cases run one bond between two glass spheres along x (the lower id at the
origin, the other at L0). Held still (no integrator) with a velocity or spin of its own,
each force evaluation advances the bond's state by exactly one step of that motion (as in
test_bond_energy.py); pulled by ``fix move``, the distance at step n is L0 + v n dt. The
analytic stresses at the breaking step follow.
"""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pandas as pd
import pytest

from lammps_cases import PLUGIN_HEAD, SMALL, bpm_data, plugin_folder
from wrapper.run.lammps.loader import lmp_executable

E, G, D, L0 = 4e8, 1.5e8, 2e-4, 5e-4
A, I = math.pi * D**2 / 4, math.pi * D**4 / 64
DT = 1e-8
STRENGTH = 5e7  # Pa
EVERY = 7  # store/local and dump interval: rows gathered between publications


def break_one_bond(tmp_path, *, velocity=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0), pull: float = 0.0,
                   sigma: float = STRENGTH, tau: float = STRENGTH, rule: str = "standard", steps: int = 4000):
    """The rows of broken_bonds.txt (step, id1, id2, mode, normal and tangential stress)
    of one bond along x: sphere 2 held still with ``velocity`` [m/s] and ``omega`` [1/s]
    of its own, or moved along +x at ``pull`` m/s (fix move)."""
    data = bpm_data([(5e-4, 0.0, 0.0, 0.0), (5e-4, L0, 0.0, 0.0)], [(1, 2)],
                    [(0, 0, 0, 0, 0, 0), (*velocity, *omega)])
    folder = plugin_folder(tmp_path, "two.data", data)
    move = f"group mover id 2\nfix pull mover move linear {pull!r} 0 0\n" if pull else ""
    (folder / "in.test").write_text(
        PLUGIN_HEAD + "read_data two.data\n"
        f"bond_style musen/elastic breakage {rule} store/local brk {EVERY}\n"
        f"bond_coeff 1 {E!r} {G!r} {D!r} {L0!r} {sigma!r} {tau!r}\npair_style zero 1e-3\npair_coeff * *\n"
        f"timestep {DT!r}\n{move}"
        f"dump brk all local {EVERY} broken_bonds.txt f_brk[1] f_brk[2] f_brk[3] f_brk[4] f_brk[5] f_brk[6]\n"
        "dump_modify brk header no format float %.17g\n"
        f"thermo {steps}\nrun {steps}\n")
    out = subprocess.run([lmp_executable(), "-in", "in.test", "-log", "none"], cwd=folder, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr
    text = (folder / "broken_bonds.txt").read_text() if (folder / "broken_bonds.txt").exists() else ""
    return [[float(v) for v in line.split()] for line in text.splitlines() if line.strip()]


def _first_at_least(values, limit: float) -> int:
    return next(n for n, v in enumerate(values) if v >= limit)


@pytest.mark.parametrize("rule", ["standard", "alternative"])
def test_a_pulled_bond_breaks_in_normal_mode_at_the_strength(tmp_path, rule):
    v = 10.0  # m/s: 0.08 MPa of normal stress a step (E v dt / L0)
    rows = break_one_bond(tmp_path, pull=v, rule=rule, steps=1000)
    assert len(rows) == 1
    step, id1, id2, mode, normal, tangential = rows[0]
    # The normal stress at step n, in the bond's own arithmetic: |F_n| / A with
    # F_n = -A E (r - L0) / L0, r = L0 + v n dt (fix move's position).
    stress = [abs(-1 * A * E * ((L0 + v * (n * DT)) - L0) / L0) / A for n in range(1000)]
    n = _first_at_least(stress, STRENGTH)
    assert (step, id1, id2, mode) == (n, 1, 2, 1)  # the first step it is met; 1: normal
    assert normal == pytest.approx(stress[n], rel=1e-13, abs=0)
    assert STRENGTH <= normal < STRENGTH + E * v * DT / L0 * 1.001  # at the strength, within one step's rise
    assert tangential == 0.0  # pulled straight: no shear, no torsion


def _sheared(n: int, v: float) -> float:
    """The shear stress |F_t| / A after n steps of the tangential velocity v: u_t = n dt v
    (summed step by step, as the bond does), F_t = G A / L0 u_t."""
    u = 0.0
    for _ in range(n):
        u = u + v * DT
    return abs(u * (G * A / L0)) / A


def test_a_sheared_bond_breaks_in_shear_mode(tmp_path):
    v = 30.0  # m/s across the bond (held still: the overlap grows by v dt a step, 0.09 MPa)
    rows = break_one_bond(tmp_path, velocity=(0.0, v, 0.0), steps=1000)
    assert len(rows) == 1
    step, id1, id2, mode, normal, tangential = rows[0]
    stress = [G * n * DT * v / L0 for n in range(1000)]
    n = _first_at_least(stress, STRENGTH)
    assert (id1, id2, mode) == (1, 2, 2)  # 2: shear
    assert step == pytest.approx(n, abs=1)  # the analytic line, within the round-off of a step
    assert tangential == pytest.approx(_sheared(int(step), v), rel=1e-12, abs=0)
    assert STRENGTH <= tangential < STRENGTH + G * DT * v / L0 * 1.001
    assert _sheared(int(step) - 1, v) < STRENGTH  # it broke at the first step it could
    assert normal == 0.0  # no stretch, no bending


@pytest.mark.parametrize("rule", ["standard", "alternative"])
def test_a_twisted_bond_breaks_in_shear_mode(tmp_path, rule):
    w = 1e5  # 1/s about the bond's axis: M_n grows by 2 G I / L0 w dt a step (0.03 MPa of stress)
    rows = break_one_bond(tmp_path, omega=(w, 0.0, 0.0), rule=rule)
    assert len(rows) == 1
    step, id1, id2, mode, normal, tangential = rows[0]
    # |M_n| D / (4 I) with M_n = 2 G I / L0 w n dt
    per_step = 2 * G * I / L0 * w * DT * D / (4 * I)
    assert (id1, id2, mode) == (1, 2, 2)
    assert tangential == pytest.approx(step * per_step, rel=1e-9)
    assert STRENGTH <= tangential < STRENGTH + per_step * 1.001
    assert normal == 0.0


def test_bending_is_the_normal_criterion_and_both_at_once_is_mode_3(tmp_path):
    """Spun across the bond, sphere 2 bends it (the normal criterion: |M_t| D / (2 I)) and
    shears it (its contact point moves at w L0 / 2). With strengths between what the two
    stresses reach at steps k - 1 and k, both criteria are met first at step k."""
    w, k = 2e4, 300
    bend = E * I / L0 * w * DT * D / (2 * I)  # normal stress a step [Pa]
    shear = G * A / L0 * (w * L0 / 2) * DT / A  # shear stress a step [Pa]
    rows = break_one_bond(tmp_path / "normal", omega=(0.0, 0.0, w), sigma=(k - 0.5) * bend, tau=1e12)
    step, *_, mode, normal, tangential = rows[0]
    assert (step, mode) == (k, 1)
    assert normal == pytest.approx(k * bend, rel=1e-9) and tangential == pytest.approx(k * shear, rel=1e-9)
    rows = break_one_bond(tmp_path / "both", omega=(0.0, 0.0, w), sigma=(k - 0.5) * bend, tau=(k - 0.5) * shear)
    step, *_, mode, normal, tangential = rows[0]
    assert (step, mode) == (k, 3)
    # alternative: the same terms alone (bending is the normal one, in tension or unloaded
    # here: strain 0 counts as compression, so bending alone does not break it)
    rows = break_one_bond(tmp_path / "alt", omega=(0.0, 0.0, w), sigma=(k - 0.5) * bend, tau=1e12,
                          rule="alternative", steps=2 * k)
    assert rows == []


def test_a_stretched_bond_bent_alone_breaks_in_normal_mode_with_alternative(tmp_path):
    """The alternative rule's bending term acts in tension: a bond held stretched and bent
    breaks by it (mode normal) although its normal force alone is far from the strength."""
    w, k = 2e4, 300
    bend = E * I / L0 * w * DT * D / (2 * I)
    data = bpm_data([(5e-4, 0.0, 0.0, 0.0), (5e-4, L0 * 1.001, 0.0, 0.0)], [(1, 2)],
                    [(0, 0, 0, 0, 0, 0), (0, 0, 0, 0, 0, w)])
    folder = plugin_folder(tmp_path, "two.data", data)
    (folder / "in.test").write_text(
        PLUGIN_HEAD + "read_data two.data\nbond_style musen/elastic breakage alternative store/local brk 1\n"
        f"bond_coeff 1 {E!r} {G!r} {D!r} {L0!r} {(k - 0.5) * bend!r} 1e12\npair_style zero 1e-3\npair_coeff * *\n"
        f"timestep {DT!r}\ndump brk all local 1 broken_bonds.txt f_brk[1] f_brk[4] f_brk[5]\n"
        "dump_modify brk header no format float %.17g\nrun 1000\n")
    out = subprocess.run([lmp_executable(), "-in", "in.test", "-log", "none"], cwd=folder, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-2000:]
    step, mode, normal = (float(v) for v in (folder / "broken_bonds.txt").read_text().split())
    assert (step, mode) == (k, 1)
    # the recorded normal stress is the standard criterion's sum: stretch + bending
    assert normal == pytest.approx(E * 0.001 + k * bend, rel=1e-6)


# --- broken_bonds.csv and the analysis: a tiny agglomerate compressed until it breaks ---

@pytest.fixture(scope="module")
def broken_run(tmp_path_factory):
    from wrapper import generate_agglomerate
    from wrapper.deck.settings import SimulationSettings
    from wrapper.microstructure.io import write_agglomerate
    from wrapper.run import compress

    base = tmp_path_factory.mktemp("failure")
    write_agglomerate(generate_agglomerate(SMALL, 1), base / "agg")
    settings = SimulationSettings().replace("compression", speed=2.0, max_deformation=0.5)
    compress(base / "agg", base / "run", settings, progress=False)
    return base


def _independent_counts(broken: pd.DataFrame, particles: pd.DataFrame, upto: float) -> dict[str, int]:
    """Counts from broken_bonds.csv (ids and times) and particles.csv (regions) alone."""
    region = particles.set_index("id").region
    gone = broken[broken.time <= upto * (1 + 1e-12)]
    cores = (region[gone.i].to_numpy() == "core").astype(int) + (region[gone.j].to_numpy() == "core").astype(int)
    return {"n_broken_core_core": int((cores == 2).sum()), "n_broken_core_shell": int((cores == 1).sum()),
            "n_broken_shell_shell": int((cores == 0).sum()),
            **{f"n_broken_{m}": int((gone["mode"] == m).sum()) for m in ("normal", "shear", "both")}}


def test_the_counts_per_region_pair_and_mode_agree_with_the_files(broken_run):
    from wrapper.analysis.run_analysis import analyze_run

    run = broken_run / "run"
    result = analyze_run(run, plot=False)
    assert result.broken, "the tiny agglomerate must break within the run"
    broken = pd.read_csv(run / "broken_bonds.csv", keep_default_na=False)
    particles = pd.read_csv(broken_run / "agg" / "particles.csv")
    assert list(broken.columns) == ["time", "i", "j", "mode", "normal_stress", "tangential_stress", "region_i",
                                    "region_j"]
    # every row: a mode, the stresses of its criterion, the regions of particles.csv
    assert set(broken["mode"]) <= {"normal", "shear", "both"} and len(broken) > 0
    region = particles.set_index("id").region
    assert (broken.region_i.to_numpy() == region[broken.i].to_numpy()).all()
    assert (broken.region_j.to_numpy() == region[broken.j].to_numpy()).all()
    strength = 5e7  # the default binder's normal and tangential strength [Pa]
    normal = broken["mode"] == "normal"
    assert (broken.normal_stress[normal] >= strength).all() and (broken.tangential_stress[normal] < strength).all()
    shear = broken["mode"] == "shear"
    assert (broken.tangential_stress[shear] >= strength).all() and (broken.normal_stress[shear] < strength).all()

    data = json.loads((run / "breakage.json").read_text())
    for at, time, total in (("", result.time_at_breakage, result.n_broken_bonds),
                            ("_at_peak", None, result.n_broken_bonds_at_peak)):
        if time is None:  # the peak's time: the sample of the largest force before breakage
            force = pd.read_csv(run / "force.csv")
            upto = force[force.time <= result.time_at_breakage * (1 + 1e-12)]
            time = float(upto.time[upto.force_top.idxmax()])
        expected = _independent_counts(broken, particles, time)
        got = {key: data[key + at] for key in expected}
        assert got == expected, at
        assert sum(got[f"n_broken_{p}"] for p in ("core_core", "core_shell", "shell_shell")) == total
        assert sum(got[f"n_broken_{m}"] for m in ("normal", "shear", "both")) == total
    assert result.n_broken_bonds_at_peak <= result.n_broken_bonds
    assert data["n_broken_bonds"] == int((broken.time <= result.time_at_breakage * (1 + 1e-12)).sum())


def test_an_old_run_folder_reads_with_its_modes_unknown(broken_run, tmp_path):
    """A folder from before the failure modes: broken_bonds.txt of three columns,
    broken_bonds.csv of time,i,j. It analyses as before; the regions come from the
    agglomerate's particles.csv, the counts per mode are unknown (None)."""
    import shutil

    from wrapper.analysis.run_analysis import analyze_run, read_breakage
    from wrapper.run.outputs import read_broken_csv

    new = read_breakage(broken_run / "run").result
    old = tmp_path / "old"
    shutil.copytree(broken_run / "run", old)
    for name in ("breakage.json", "fragments.json"):
        (old / name).unlink(missing_ok=True)
    raw = (old / "broken_bonds.txt").read_text().splitlines()
    (old / "broken_bonds.txt").write_text("".join(" ".join(line.split()[:3]) + " \n" for line in raw))
    table = pd.read_csv(old / "broken_bonds.csv")
    table[["time", "i", "j"]].to_csv(old / "broken_bonds.csv", index=False, float_format="%.17g")
    csv = read_broken_csv(old)
    assert len(csv) == len(table) and set(csv.mode) == {""} and np.isnan(csv.normal_stress).all()
    result = analyze_run(old, plot=False)
    for key in ("broken", "deformation_at_breakage", "breakage_energy", "n_broken_bonds", "n_fragments",
                "n_broken_core_core", "n_broken_core_shell", "n_broken_shell_shell", "n_broken_bonds_at_peak",
                "n_broken_core_shell_at_peak"):
        assert getattr(result, key) == getattr(new, key), key
    assert result.n_broken_normal is None and result.n_broken_shear_at_peak is None
    # Without its agglomerate (moved away) the regions are unknown too; the CSV of a new
    # folder keeps them.
    record = json.loads((old / "run.json").read_text())
    record["agglomerate"]["folder"] = str(tmp_path / "gone")
    (old / "run.json").write_text(json.dumps(record))
    assert read_breakage(old).result.n_broken_core_core is None
    moved = tmp_path / "moved"
    shutil.copytree(broken_run / "run", moved)
    (moved / "run.json").write_text(json.dumps({**json.loads((moved / "run.json").read_text()),
                                                "agglomerate": record["agglomerate"]}))
    again = read_breakage(moved).result
    assert again.n_broken_core_core == new.n_broken_core_core and again.n_broken_normal == new.n_broken_normal


def test_a_corrupt_mode_is_refused(broken_run, tmp_path):
    import shutil

    from wrapper.errors import DataError
    from wrapper.run.outputs import read_broken_csv, read_broken_raw

    bad = tmp_path / "bad"
    shutil.copytree(broken_run / "run", bad)
    text = (bad / "broken_bonds.csv").read_text().splitlines()
    parts = text[1].split(",")
    parts[3] = "torsion"
    (bad / "broken_bonds.csv").write_text("\n".join([text[0], ",".join(parts), *text[2:]]) + "\n")
    with pytest.raises(DataError, match="line 2: mode must be"):
        read_broken_csv(bad)
    raw = (bad / "broken_bonds.txt").read_text().splitlines()
    fields = raw[0].split()
    fields[3] = "4"
    (bad / "broken_bonds.txt").write_text("\n".join([" ".join(fields), *raw[1:]]) + "\n")
    with pytest.raises(DataError, match="mode must be 1"):
        read_broken_raw(bad, 1e-8)
