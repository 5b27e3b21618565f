"""The deck docs/plugin/examples/in.bpm.impact.musen (this project's own, written after the
kind of experiment of LAMMPS's examples/bpm/impact): a bonded ball dropped on a bonded
disk, every bond bond_style musen/elastic, run as shipped but smaller, with its `index`
variables: a disk of radius 7.5 (of 25) and a ball of 2.5 (of 8), 1000 steps (of 6000),
568 spheres, under a second.

What it must show, each with the number measured at this size and the margin allowed
(the count of broken bonds moves steeply with anything near the bonds' strength, so the
assertions are shares and orders, not exact counts):

- no bond breaks before the ball touches (the first break at step 207, contact at 118),
  the first ones right under the ball, and only in the disk (its bonds 5 times weaker);
- bonds break where the ball came down: 35.5 % of the disk's bonds within a ball radius
  of the axis, 3.0 % of those beyond two radii (asked: 20 % and 4 times the outer share;
  three seeds of the disorder gave 26 to 38 % and 3.8 to 30 times);
- the ball is stopped and sent back at 11 % of its momentum, the disk takes it all (and
  that 11 %: it moves away with 1.11 of the ball's momentum); the total is kept to
  round-off (measured 9e-16 of the ball's momentum; pair, bond and integrator conserve
  it), no sphere is lost (shrink-wrapped box), the thermo columns agree with the atoms;
- energy only goes (contact damping, the energy broken bonds took along): kinetic and
  bond energy at the end are 0.48 of the start, and no thermo row exceeds the start.
  (Not angular momentum: LAMMPS's granular contact turns each sphere by its radius times
  the tangential force, not by its distance to the contact point; musen/elastic alone
  keeps it to round-off, tests/test_plugin_force_style.py.)"""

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
PLATE_R, BALL_R, STEPS = 7.5, 2.5, 1000
SPEED, DT, BOND_CUT = 0.05, 0.05, 1.3  # the deck's (checked in the first test)
DISK_TOP = 1.0  # half the deck's thickness: the disk lies at |z| <= 1
DUMP = ("write_dump all custom {} id mass radius x y z vx vy vz omegax omegay omegaz "
        "modify format float %.17g\n")
COLUMNS = ["Step", "KinEng", "c_spin", "PotEng", "E_bond", "v_bonds", "v_pz_ball", "v_pz_plate"]


def _atoms(path: Path) -> np.ndarray:
    rows = np.loadtxt(path, skiprows=9)
    return rows[np.argsort(rows[:, 0])]


def _commands(text: str) -> list[list[str]]:
    return [line.split("#")[0].split() for line in text.splitlines() if line.split("#")[0].strip()]


def _thermo(folder: Path) -> np.ndarray:
    """The rows of the last run's thermo table (the deck's own run is a setup, 0 steps)."""
    log = (folder / "log.lammps").read_text().splitlines()
    head = max(k for k, line in enumerate(log) if line.split() == COLUMNS)
    rows = [line.split() for line in log[head + 1:head + 2 + STEPS // 100]]
    return np.array(rows, dtype=float)


@pytest.fixture(scope="module")
def impact(tmp_path_factory):
    folder = tmp_path_factory.mktemp("impact")
    shutil.copy(EXAMPLES / DECK, folder / DECK)
    shutil.copy(plugin_build.plugin_library(), folder / plugin_build.PLUGIN_NAME)
    # the deck as shipped, its sizes set before it runs (its `run ${nsteps}` a setup), then
    # the run, with the atoms written before and after
    (folder / "in.test").write_text(
        f"variable plate_r index {PLATE_R}\nvariable ball_r index {BALL_R}\n"
        f"variable nsteps index 0\ninclude {DECK}\n" + DUMP.format("start.dump")
        + f"run {STEPS}\n" + DUMP.format("end.dump"))
    out = subprocess.run([lmp_executable(), "-in", "in.test", "-log", "log.lammps"], cwd=folder,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    return folder


def test_the_deck_is_this_projects_with_musen_bonds():
    text = (EXAMPLES / DECK).read_text()
    assert "bpm/rotational" not in text and "in.bpm.impact.rotational" not in text
    commands = _commands(text)
    index = {c[1]: c[3] for c in commands if c[0] == "variable" and c[2] == "index"}
    assert {"plate_r", "ball_r", "nsteps"} <= set(index)
    assert float(index["speed"]) == SPEED and float(index["thickness"]) == 2 * DISK_TOP
    assert ["plugin", "load", "./musen_plugin.so"] in commands
    assert ["bond_style", "musen/elastic", "store/local", "broken", "100"] in commands
    assert ["fix", "move", "all", "musen/nve"] in commands
    assert ["pair_style", "granular"] in commands  # LAMMPS's own
    assert ["timestep", str(DT)] in commands
    assert all(c[-1] == str(BOND_CUT) for c in commands if c[0] == "create_bonds")
    # bonds of every length, one type per body: L0 NULL; the ball's stronger
    coeffs = {c[1]: c[2:] for c in commands if c[0] == "bond_coeff"}
    assert [v[3] for v in coeffs.values()] == ["NULL", "NULL"]
    assert float(coeffs["2"][4]) >= 4 * float(coeffs["1"][4]) and float(coeffs["2"][5]) >= 4 * float(coeffs["1"][5])


def test_the_ball_breaks_the_disk_where_it_comes_down(impact):
    start, end = _atoms(impact / "start.dump"), _atoms(impact / "end.dump")
    assert len(end) == len(start) > 500  # nothing lost
    ids, x = start[:, 0].astype(int), start[:, 3:6]
    plate = x[:, 2] < DISK_TOP + 0.1  # the disk at |z| <= 1, the ball above 1.8
    assert 450 < plate.sum() < len(start) - 50
    # the disk's bonds, as create_bonds made them: every pair of the disk within the cutoff
    xp, idp = x[plate], ids[plate]
    d = np.linalg.norm(xp[:, None] - xp[None], axis=-1)
    i, j = np.nonzero(np.triu(d <= BOND_CUT, 1))
    assert 2000 < len(i) and d[i, j].min() > 1.0  # no bonded pair starts in contact
    off_axis = np.hypot(*((xp[i] + xp[j]) / 2)[:, :2].T)
    bond = {(idp[a], idp[b]): k for k, (a, b) in enumerate(zip(i, j))}

    broken = np.atleast_2d(np.loadtxt(impact / "broken_bonds.txt"))
    assert 80 <= len(broken) <= 350  # measured 177, of 2298 in the disk
    steps, lo, hi = broken[:, 0], broken[:, 1].astype(int), broken[:, 2].astype(int)
    assert np.all(lo < hi) and len({*zip(lo, hi)}) == len(broken)  # lower, higher ID; once
    assert set(broken[:, 3]) <= {1, 2, 3}
    # the thermo's intact bonds fell by as many as were recorded
    thermo = _thermo(impact)
    assert thermo[0, 5] - thermo[-1, 5] == len(broken)
    # all in the disk (measured: all)
    where = np.array([bond.get((a, b), -1) for a, b in zip(lo, hi)])
    assert np.all(where >= 0)
    # none before the ball touches: its free flight over the clearance
    gap = np.linalg.norm(xp[:, None] - x[~plate][None], axis=-1).min() - 1.0
    touch = gap / SPEED / DT
    assert 80 < touch < 160 and np.all(steps > touch) and np.all(steps <= STEPS)
    # the first tenth of them right under the ball (measured: within 1.2 of the axis)
    order = np.argsort(steps, kind="stable")
    assert off_axis[where[order[:len(order) // 10]]].max() <= BALL_R
    # where it came down a third of the bonds broke, far out hardly any
    gone = np.zeros(len(i), bool)
    gone[where] = True
    inner, outer = off_axis <= BALL_R, off_axis > 2 * BALL_R
    assert gone[inner].mean() >= 0.2  # measured 0.355
    assert gone[inner].mean() >= 4 * gone[outer].mean()  # measured 0.030 beyond two radii


def test_momentum_stays_and_energy_goes(impact):
    start, end = _atoms(impact / "start.dump"), _atoms(impact / "end.dump")

    def budget(a):
        m, r, v, w = a[:, 1], a[:, 2], a[:, 6:9], a[:, 9:12]
        p = (m[:, None] * v).sum(axis=0)
        e = 0.5 * (m * (v**2).sum(axis=1)).sum() + 0.5 * (0.4 * m * r**2 * (w**2).sum(axis=1)).sum()
        return p, e

    (p0, e0), (p1, e1) = budget(start), budget(end)
    assert p0[2] == pytest.approx(-SPEED * start[start[:, 5] > DISK_TOP + 0.1, 1].sum(), rel=1e-12)
    assert np.abs(p1 - p0).max() <= 1e-12 * abs(p0[2])
    # the ball is stopped and thrown back a little (measured -0.11), the disk takes the rest
    ball = start[:, 5] > DISK_TOP + 0.1
    p_ball, p_disk = (end[ball, 1] * end[ball, 8]).sum(), (end[~ball, 1] * end[~ball, 8]).sum()
    assert -0.3 < p_ball / p0[2] < 0.05
    assert 0.95 < p_disk / p0[2] < 1.3
    # the thermo (totals: norm no) says the same
    thermo = _thermo(impact)
    assert thermo[-1, 0] == STEPS
    assert thermo[-1, 6] == pytest.approx(p_ball, rel=1e-6, abs=1e-9 * abs(p0[2]))
    assert thermo[-1, 7] == pytest.approx(p_disk, rel=1e-6)
    assert thermo[-1, 1] + thermo[-1, 2] == pytest.approx(e1, rel=1e-6)
    # at the start kinetic energy is all there is (bonds unloaded, nothing in contact);
    # the granular contacts' elastic energy is not tallied, so pe is the bonds' alone
    assert thermo[0, 3] == thermo[0, 4] == 0.0 and thermo[0, 1] == pytest.approx(e0, rel=1e-6)
    assert np.all(thermo[:, 3] == thermo[:, 4])
    total = thermo[:, 1] + thermo[:, 2] + thermo[:, 4]
    assert np.all(total <= e0 * (1 + 1e-6))
    assert thermo[-1, 4] > 0.0 and total[-1] < 0.7 * e0  # measured 0.48
