"""The compiled bond used in ways our decks do not (issue 32, part 5): each either works
correctly or is a LAMMPS error, never silently wrong state."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from wrapper.run.lammps import plugin_build
from wrapper.run.lammps.loader import lmp_executable

HEAD = "plugin load ./musen_plugin.so\nunits si\natom_style bpm/sphere\nnewton on off\ncomm_modify vel yes\n"
COEFF = "bond_coeff 1 4e8 1.5e8 2e-4 5e-4 1e12 1e12\n"
PAIR = "pair_style zero 1e-3\npair_coeff * *\n"


def _folder(tmp_path: Path, atoms: int = 2) -> Path:
    rows = ["1 1 1 0.0005 2500 0 0 0", "2 1 1 0.0005 2500 0.0005 0 0", "3 1 1 0.0005 2500 0 0.0005 0"][:atoms]
    vel = ["1 0 0 0 0 0 0", "2 0 0.01 0 0 0 0", "3 0 0 0 0 0 0"][:atoms]
    (tmp_path / "d.data").write_text(
        f"pair\n\n{atoms} atoms\n1 bonds\n1 atom types\n1 bond types\n2 extra bond per atom\n\n"
        "-0.01 0.01 xlo xhi\n-0.01 0.01 ylo yhi\n-0.01 0.01 zlo zhi\n\nAtoms # bpm/sphere\n\n" + "\n".join(rows)
        + "\n\nVelocities\n\n" + "\n".join(vel) + "\n\nBonds\n\n1 1 1 2\n")
    shutil.copy(plugin_build.plugin_library(), tmp_path / plugin_build.PLUGIN_NAME)
    return tmp_path


def _lmp(folder: Path, text: str) -> subprocess.CompletedProcess:
    (folder / "in.test").write_text(text)
    return subprocess.run([lmp_executable(), "-in", "in.test", "-log", "none"], cwd=folder, capture_output=True,
                          text=True, timeout=120)


def test_hybrid_is_refused(tmp_path):
    d = _folder(tmp_path)
    out = _lmp(d, HEAD + "read_data d.data\nbond_style hybrid musen/elastic\nbond_coeff 1 musen/elastic "
               + COEFF.split(" ", 2)[2] + PAIR + "run 1\n")
    assert out.returncode != 0 and "cannot be a sub-style of bond_style hybrid" in out.stdout


def test_minimize_is_refused(tmp_path):
    d = _folder(tmp_path)
    out = _lmp(d, HEAD + "read_data d.data\nbond_style musen/elastic\n" + COEFF + PAIR + "minimize 0 0 10 10\n")
    assert out.returncode != 0 and "cannot be minimized" in out.stdout


def _tangential_energy(stdout: str) -> float:
    rows = [line.split() for line in stdout.splitlines() if line.split()[:1] == ["0"] and len(line.split()) == 3]
    return float(rows[-1][2])


def test_a_bond_created_in_a_freed_slot_starts_from_zero(tmp_path):
    """delete_bonds then create_bonds: the new bond 1-3 takes the slot of atom 1 where the
    sheared bond 1-2 kept its state; it must not inherit that state."""
    d = _folder(tmp_path, atoms=3)
    out = _lmp(d, HEAD + "read_data d.data\nbond_style musen/elastic\n" + COEFF + PAIR
               + "timestep 1e-8\ncompute bl all bond/local engpot b5\ncompute s all reduce sum c_bl[*] inputs local\n"
               "thermo_style custom step c_s[1] c_s[2]\nthermo_modify format float %.17g\nthermo 50\nrun 50\n"
               "delete_bonds all bond 1 remove\ncreate_bonds single/bond 1 1 3\n"
               "velocity all set 0 0 0\nreset_timestep 0\nrun 0\n")
    assert out.returncode == 0, out.stdout[-1500:]
    lines = [line.split() for line in out.stdout.splitlines()]
    loaded = [row for row in lines if row[:1] == ["50"] and len(row) == 3]
    assert float(loaded[-1][2]) > 0.0  # bond 1-2 was sheared
    # The new bond 1-3 at its rest length: no energy at all (a stale state would carry the shear).
    assert _tangential_energy(out.stdout) == 0.0
    fresh = [row for row in lines if row[:1] == ["0"] and len(row) == 3][-1]
    assert float(fresh[1]) == 0.0


def test_more_bond_slots_keep_every_state(tmp_path):
    """A second read_data ... add with more bonds per atom widens the rows of the state."""
    d = _folder(tmp_path)
    (d / "more.data").write_text(
        "pair\n\n2 atoms\n1 bonds\n1 atom types\n1 bond types\n4 extra bond per atom\n\n"
        "-0.01 0.01 xlo xhi\n-0.01 0.01 ylo yhi\n-0.01 0.01 zlo zhi\n\nAtoms # bpm/sphere\n\n"
        "1 1 1 0.0005 2500 0.003 0 0\n2 1 1 0.0005 2500 0.0035 0 0\n\nBonds\n\n1 1 1 2\n")
    common = (HEAD + "read_data d.data extra/bond/per/atom 0\nbond_style musen/elastic\n" + COEFF + PAIR
              + "timestep 1e-8\nthermo_style custom step ebond\nthermo_modify format float %.17g\nthermo 50\n")
    out = _lmp(d, common + "run 50\nread_data more.data add append extra/bond/per/atom 4\nrun 0\n")
    assert out.returncode == 0, out.stdout[-1500:]
    energies = [row for row in (line.split() for line in out.stdout.splitlines()) if len(row) == 2
                and row[0] == "50"]
    assert len(energies) >= 2 and energies[-1][1] == energies[0][1]  # bond 1-2's energy kept


@pytest.mark.parametrize("profile", ["granular", "default"])
def test_newton_bond_on_gives_the_run_of_off(tmp_path, profile, ranks=2):
    import numpy as np

    from lammps_cases import SMALL
    from wrapper import generate_agglomerate, write_agglomerate
    from wrapper.deck.settings import SimulationSettings
    from wrapper.run.lammps.deck import render_deck
    from wrapper.microstructure.io import read_agglomerate
    from wrapper.run.lammps.loader import mpiexec_executable

    write_agglomerate(generate_agglomerate(SMALL, 3), tmp_path / "agg")
    settings = SimulationSettings.from_mapping({"profile": profile}).replace("compression", max_deformation=0.03,
                                                                              speed=2.0)
    deck = render_deck(read_agglomerate(tmp_path / "agg"), settings, (0.0, 0.0, 1.0))
    curves = {}
    for newton in ("off", "on"):
        run = tmp_path / newton
        run.mkdir()
        deck.write(run)
        text = (run / "in.compress").read_text()
        # the default's contacts need newton_pair off on more than one rank
        pair = "off" if profile == "default" else "on"
        assert f"newton          {pair} off" in text
        (run / "in.compress").write_text(text.replace(f"newton          {pair} off", f"newton          {pair} {newton}"))
        out = subprocess.run([mpiexec_executable(), "-n", str(ranks), lmp_executable(), "-in", "in.compress",
                              "-log", "log.lammps", "-screen", "none"], cwd=run, capture_output=True, text=True,
                             timeout=300)
        assert out.returncode == 0, (run / "log.lammps").read_text()[-1500:]
        curves[newton] = np.loadtxt(run / "force.txt")
    off, on = curves["off"], curves["on"]
    assert off.shape == on.shape
    peak = np.abs(off[:, 4]).max()
    # the same model, its sums in another order: equal to round-off growing over the run.
    # MUSEN's contact law amplifies round-off far faster (its rolling torque at the platens
    # flips with the spin; another atom order on one rank parts the curves as much): there
    # the first 1.2 % of the compression agree to 1e-9.
    if profile == "granular":
        assert np.max(np.abs(on[:, 4] - off[:, 4])) <= 1e-3 * peak
    else:
        early = off[:, 3] < 0.012
        assert early.sum() > 50 and np.max(np.abs(on[early, 4] - off[early, 4])) <= 1e-9 * peak
    assert np.array_equal(on[:, 6], off[:, 6]) or np.abs(on[:, 6] - off[:, 6]).max() <= 2
