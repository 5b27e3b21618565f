"""A deck that is not ours: LAMMPS's examples/bpm/impact/in.bpm.impact.rotational with its
bond style replaced by musen/elastic (docs/plugin/examples/in.bpm.impact.musen, its
provenance in its head), run as shipped, smaller: a disk of radius 5 lattice units (of
the original's 20) and a ball of 2 (of 6), 1000 steps (of 7500), about 600 spheres.

The ball hits the plate at 0.05 (lj units): bonds break in the plate where it is hit and
hardly in the ball (4 times stronger; here 76 broken, all in the plate), the ball stops
and the plate takes its momentum, nothing leaves the box, the total momentum stays
what it was (to round-off: pair, bond and integrator conserve it), and the energy only
goes (contact damping, broken bonds). (Not the angular momentum: LAMMPS's granular
contact turns each sphere by its radius times the tangential force, not by its distance
to the contact point, which misses overlap x F_t per contact, here 5e-4 of the orbital
scale; musen/elastic alone keeps it to round-off, tests/test_plugin_force_style.py.)"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from wrapper.run.lammps import plugin_build
from wrapper.run.lammps.loader import lmp_executable

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "plugin" / "examples"
DECK = "in.bpm.impact.musen"
LATTICE = 4.0 ** (1 / 3)  # fcc 1.0: the lattice spacing in sigma
DISK, BALL, BALL_X, STEPS = 5.0, 2.0, 3.5, 1000
DUMP = ("write_dump all custom {} id mass radius x y z vx vy vz omegax omegay omegaz "
        "modify format float %.17g\n")


def _atoms(path: Path) -> np.ndarray:
    rows = np.loadtxt(path, skiprows=9)
    return rows[np.argsort(rows[:, 0])]


@pytest.fixture(scope="module")
def impact(tmp_path_factory):
    folder = tmp_path_factory.mktemp("impact")
    shutil.copy(EXAMPLES / DECK, folder / DECK)
    shutil.copy(plugin_build.plugin_library(), folder / plugin_build.PLUGIN_NAME)
    # the deck as shipped, its sizes set before it runs (its `run ${steps}` a setup), then
    # the run, with the atoms written before and after
    (folder / "in.test").write_text(
        f"variable disk_radius index {DISK}\nvariable ball_radius index {BALL}\nvariable ball_x index {BALL_X}\n"
        f"variable steps index 0\ninclude {DECK}\n" + DUMP.format("start.dump") + f"run {STEPS}\n"
        + DUMP.format("end.dump"))
    out = subprocess.run([lmp_executable(), "-in", "in.test", "-log", "log.lammps"], cwd=folder,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    return folder


def test_the_deck_is_lammps_example_with_the_bond_replaced():
    text = (EXAMPLES / DECK).read_text()
    assert "examples/bpm/impact/in.bpm.impact.rotational" in text and "9417e41676a43e91224e53988b1537c7b02172d1" in text
    commands = [line.split("#")[0].split() for line in text.splitlines() if line.split("#")[0].strip()]
    styles = [c for c in commands if c[0] in ("bond_style", "pair_style", "fix", "atom_style", "special_bonds")]
    assert ["bond_style", "musen/elastic", "store/local", "brkbond", "100"] in styles
    assert ["pair_style", "gran/hooke/history", "1.0", "NULL", "0.5", "NULL", "0.1", "1"] in styles  # LAMMPS's own
    assert ["fix", "1", "all", "nve/bpm/sphere"] in styles
    assert not any("bpm/rotational" in " ".join(c) for c in commands)
    # one type for all the plate's bonds, of every length: L0 NULL
    assert [c[5] for c in commands if c[0] == "bond_coeff"] == ["NULL", "NULL"]


def test_a_ball_through_a_plate_breaks_the_plate_where_it_hits(impact):
    start, end = _atoms(impact / "start.dump"), _atoms(impact / "end.dump")
    assert len(end) == len(start) > 500  # nothing lost (the deck ignores lost atoms: counted here)
    ids = start[:, 0].astype(int)
    plate = set(ids[start[:, 3] < 0.5 * LATTICE + 0.2])  # the disk lies at |x| <= 0.5 lattice units
    assert 250 < len(plate) < len(start) - 100
    broken = np.atleast_2d(np.loadtxt(impact / "brokenDump"))
    assert len(broken) >= 20
    steps, i, j = broken[:, 0], broken[:, 1].astype(int), broken[:, 2].astype(int)
    assert np.all((steps > 0) & (steps <= STEPS)) and np.all(i < j)  # step, lower ID, higher ID
    in_plate = np.array([a in plate and b in plate for a, b in zip(i, j)])
    assert in_plate.mean() >= 0.9  # the ball's bonds are 4 times stronger
    # where the ball came down: the broken bonds' midpoints (as created) lie within about a
    # ball radius of the axis, on a plate of 2.5 times that radius
    where = {int(k): row for k, row in zip(ids, start)}
    mid = np.array([(where[a][3:6] + where[b][3:6]) / 2 for a, b in zip(i[in_plate], j[in_plate])])
    off_axis = np.hypot(mid[:, 1], mid[:, 2])
    assert np.quantile(off_axis, 0.9) <= 1.5 * BALL * LATTICE


def test_momentum_stays_and_energy_goes(impact):
    start, end = _atoms(impact / "start.dump"), _atoms(impact / "end.dump")

    def budget(a):
        m, r, x, v, w = a[:, 1], a[:, 2], a[:, 3:6], a[:, 6:9], a[:, 9:12]
        inertia = 0.4 * m * r**2
        p = (m[:, None] * v).sum(axis=0)
        e = 0.5 * (m * (v**2).sum(axis=1)).sum() + 0.5 * (inertia * (w**2).sum(axis=1)).sum()
        return p, e

    (p0, e0), (p1, e1) = budget(start), budget(end)
    assert p0[0] < 0.0
    assert np.abs(p1 - p0).max() <= 1e-12 * abs(p0[0])
    # kinetic energy at the start is all there is (the bonds unloaded at their lengths);
    # at the end some is in the plate's bonds, less than what the impact lost
    log = (impact / "log.lammps").read_text().splitlines()
    head = max(k for k, line in enumerate(log) if line.split()[:4] == ["Step", "KinEng", "PotEng", "E_bond"])
    last = log[head + 1 + STEPS // 100].split()
    assert last[0] == str(STEPS)
    natoms = len(start)
    ebond = float(last[3]) * natoms  # lj units: thermo is per atom
    assert 0.0 < ebond and e1 + ebond < 0.9 * e0
    # the ball (a fifth of the mass) stopped: the plate took its momentum
    ball = start[:, 3] > 0.5 * LATTICE + 0.2
    assert abs((end[ball, 1] * end[ball, 6]).sum()) < 0.05 * abs(p0[0])  # -1 % (it bounced a little)
    assert (end[~ball, 1] * end[~ball, 6]).sum() == pytest.approx(p0[0], rel=0.05)
