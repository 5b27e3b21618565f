"""``bond_coeff T E G D NULL sigma tau``: each bond of type T has its own initial length L0,
its centre distance when it is first evaluated (the way LAMMPS's BPM bonds take r0), kept
in the bond's state. What LAMMPS's own decks need: ``create_bonds many`` makes bonds of
many lengths with one type (issue 32, item 7)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lammps_cases import InProcess

E, G, D = 4e8, 1.5e8, 2e-4
A = math.pi * D**2 / 4
#: Three glass spheres: bonds 1-2 (0.5 mm) and 1-3 (0.55 mm), one type, L0 NULL.
BOX = """units si
atom_style bpm/sphere
newton on off
comm_modify vel yes
region box block -0.01 0.01 -0.01 0.01 -0.01 0.01
create_box 1 box bond/types 1 extra/bond/per/atom 2 extra/special/per/atom 2
create_atoms 1 single 0 0 0 units box
create_atoms 1 single 0.0005 0 0 units box
create_atoms 1 single 0 0.00055 0 units box
set type 1 diameter 0.0004
set type 1 density 2500
pair_style zero 1e-3
pair_coeff * *
"""
LENGTHS = {2: 5e-4, 3: 5.5e-4}
BONDS = "create_bonds single/bond 1 1 2\ncreate_bonds single/bond 1 1 3\n"
COEFF = f"bond_coeff 1 {E!r} {G!r} {D!r} NULL 1e12 1e12\n"
LOCAL = ("compute bl all bond/local dist engpot force\ncompute ends all property/local batom1 batom2\n"
         "thermo_style custom step ebond\n")


def _bonds(lmp: InProcess) -> dict[int, tuple[float, float, float]]:
    """(distance, engpot, force) of each bond, by its other atom."""
    values, ends = lmp.local("bl"), lmp.local("ends")
    return {int(max(e)): tuple(v) for v, e in zip(values, ends)}


def test_a_bond_takes_its_length_at_its_first_evaluation(tmp_path):
    lmp = InProcess(tmp_path)(BOX + "bond_style musen/elastic\n" + COEFF + BONDS + LOCAL + "run 0\n")
    # at the lengths they were created with: unloaded, every one of them
    assert lmp.thermo("ebond") == 0.0
    assert np.all(lmp.atoms("f") == 0.0)
    for atom, (dist, engpot, force) in _bonds(lmp).items():
        assert dist == pytest.approx(LENGTHS[atom], rel=1e-15) and engpot == 0.0 and force == 0.0
    # pulled by 10 um each: E A dx / L0 of its own L0
    dx = 1e-5
    lmp("set atom 2 x 0.00051\nset atom 3 y 0.00056\nrun 0\n")
    f = lmp.atoms("f")
    k2, k3 = E * A / LENGTHS[2], E * A / LENGTHS[3]
    assert f[1] == pytest.approx([-k2 * dx, 0.0, 0.0], rel=1e-9, abs=1e-12)
    assert f[2] == pytest.approx([0.0, -k3 * dx, 0.0], rel=1e-9, abs=1e-12)
    assert lmp.thermo("ebond") == pytest.approx(0.5 * (k2 + k3) * dx**2, rel=1e-9)
    for atom, (_, engpot, force) in _bonds(lmp).items():
        k = E * A / LENGTHS[atom]
        assert engpot == pytest.approx(0.5 * k * dx**2, rel=1e-9)
        assert force == pytest.approx(-k * dx, rel=1e-9)  # LAMMPS's sign: attraction negative
    lmp.close()


def test_a_type_that_becomes_null_takes_the_lengths_of_that_run(tmp_path):
    lmp = InProcess(tmp_path)(BOX + "bond_style musen/elastic\n" + COEFF.replace("NULL", "5.2e-4") + BONDS
                              + LOCAL + "run 0\n")
    assert lmp.thermo("ebond") > 0.0  # both bonds away from 0.52 mm
    lmp(COEFF + "run 0\n")
    assert lmp.thermo("ebond") == 0.0
    lmp.close()


def test_the_communication_estimate_is_the_longest_bond(tmp_path):
    """LAMMPS compares its communication cutoff with the bond lengths (equilibrium_distance):
    a NULL type answers with its longest bond, as a type of that L0 does."""
    warnings = {}
    for l0 in ("NULL", "5.5e-4"):
        lmp = InProcess(tmp_path / l0)(BOX.replace("pair_style zero 1e-3", "pair_style zero 1e-4")
                                      + "bond_style musen/elastic\n" + COEFF.replace("NULL", l0) + BONDS + "run 0\n")
        warnings[l0] = [line for line in lmp.close().splitlines() if "bond length based estimate" in line]
    assert warnings["NULL"] and warnings["NULL"] == warnings["5.5e-4"]


def test_a_restart_keeps_each_bond_its_length(tmp_path):
    """The spheres move apart and spin (the lengths change from the first step on); the run
    continued from a restart file is the run that never stopped, to the bit."""
    moving = ("velocity all set 0 0 0\nset atom 2 vx 0.01\nset atom 3 vy -0.02\nset atom 3 omega 30 0 -20\n"
              "timestep 1e-8\nfix 1 all musen/nve\n")
    first = InProcess(tmp_path, "log.first")(BOX + "bond_style musen/elastic\n" + COEFF + BONDS + moving + LOCAL
                                             + f"run 300\nwrite_restart {tmp_path / 'r.restart'}\nrun 0\n")
    loaded = first.thermo("ebond"), first.atoms("f"), first.atoms("torque")
    assert loaded[0] > 0.0
    first("run 200\n")
    full = first.atoms("x"), first.atoms("f"), first.thermo("ebond")
    first.close()
    again = InProcess(tmp_path, "log.again")(f"read_restart {tmp_path / 'r.restart'}\npair_style zero 1e-3\n"
                                             "pair_coeff * *\nfix 1 all musen/nve\nthermo_style custom step ebond\n"
                                             "run 0\n")
    # the forces of the restart are those of the step it was written at
    assert again.thermo("ebond") == loaded[0]
    assert np.array_equal(again.atoms("f"), loaded[1]) and np.array_equal(again.atoms("torque"), loaded[2])
    again("run 200\n")
    assert np.array_equal(again.atoms("x"), full[0]) and np.array_equal(again.atoms("f"), full[1])
    assert again.thermo("ebond") == full[2]
    again.close()


def test_a_data_file_writes_null_and_says_the_lengths_are_lost(tmp_path):
    lmp = InProcess(tmp_path, "log.write")(BOX + "bond_style musen/elastic\n" + COEFF + BONDS + LOCAL
                                           + "run 0\nset atom 2 x 0.00051\nrun 0\n"
                                           f"write_data {tmp_path / 'out.data'}\n")
    assert lmp.thermo("ebond") > 0.0
    log = lmp.close()
    assert "and the initial lengths of the bonds with L0 NULL" in log
    coeffs = (tmp_path / "out.data").read_text().split("Bond Coeffs # musen/elastic")[1].strip().splitlines()[0]
    assert coeffs.split() == ["1", "400000000", "150000000", "0.00020000000000000001", "NULL", "1000000000000",
                              "1000000000000"]
    # read again: the stretched bond is a new bond, at its rest length now
    again = InProcess(tmp_path, "log.read")("units si\natom_style bpm/sphere\nnewton on off\ncomm_modify vel yes\n"
                                            "bond_style musen/elastic\npair_style zero 1e-3\n"
                                            f"read_data {tmp_path / 'out.data'}\npair_coeff * *\n" + LOCAL + "run 0\n")
    assert again.thermo("ebond") == 0.0
    assert _bonds(again)[2][0] == pytest.approx(5.1e-4, rel=1e-12)
    again.close()


@pytest.mark.parametrize("value", ["0", "-5e-4", "0.0"])
def test_a_length_that_is_not_positive_or_null_is_an_error(tmp_path, value):
    lmp = InProcess(tmp_path)(BOX + "bond_style musen/elastic\n")
    with pytest.raises(Exception, match=r"L0 must be > 0 or NULL \(each bond's length at its first evaluation\)"):
        lmp(COEFF.replace("NULL", value))
    lmp.close()
