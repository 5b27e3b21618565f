"""The compiled bond in a LAMMPS user's hands (issue 32, part 1): restart and data files.

A deck that writes a restart file and a fresh instance that reads it (after `plugin load`)
and goes on must give the run that never stopped, to the bit: the bond state (tangential
overlap, moments, previous bond vector) travels with the atoms in the restart file, the
bond style's settings (breakage rule, store/local) in its own part. write_data keeps the
coefficients and says plainly that it cannot keep the state.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from wrapper.run.lammps import plugin_build
from wrapper.run.lammps.loader import lmp_executable

HEAD = "plugin load ./musen_plugin.so\nunits si\natom_style bpm/sphere\nnewton on off\ncomm_modify vel yes\n"
MODEL = ("bond_style musen/elastic store/local brk 10\nbond_coeff 1 4e8 1.5e8 2e-4 5e-4 1e12 1e12\n"
         "pair_style zero 1e-3\npair_coeff * *\n")
TAIL = ("timestep 1e-8\nfix 1 all musen/nve\nthermo_style custom step ebond\nthermo_modify format float %.17g\n"
        "thermo 100\n")
DUMP = "write_dump all custom {} id x y z vx vy vz omegax omegay omegaz modify format float %.17g\n"


def _folder(tmp_path: Path) -> Path:
    # Two spheres with one bond, stretched a little, the second sliding across it and
    # spinning about and across it: every part of the state is loaded.
    (tmp_path / "two.data").write_text(
        "pair\n\n2 atoms\n1 bonds\n1 atom types\n1 bond types\n\n-0.01 0.01 xlo xhi\n-0.01 0.01 ylo yhi\n"
        "-0.01 0.01 zlo zhi\n\nAtoms # bpm/sphere\n\n1 1 1 0.0005 2500 0 0 0\n2 1 1 0.0005 2500 0.0005001 0 0\n\n"
        "Velocities\n\n1 0 0 0 0 0 0\n2 0 0.01 0 50 0 30\n\nBonds\n\n1 1 1 2\n")
    shutil.copy(plugin_build.plugin_library(), tmp_path / plugin_build.PLUGIN_NAME)
    return tmp_path


def _lmp(folder: Path, name: str, text: str) -> str:
    (folder / f"in.{name}").write_text(text)
    out = subprocess.run([lmp_executable(), "-in", f"in.{name}", "-log", f"log.{name}"], cwd=folder,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, (out.stdout + out.stderr)[-2000:]
    return out.stdout


def _atoms(path: Path) -> list[str]:
    return path.read_text().splitlines()[9:]


def test_a_run_continued_from_a_restart_file_is_the_run_that_never_stopped(tmp_path):
    d = _folder(tmp_path)
    _lmp(d, "full", HEAD + "read_data two.data\n" + MODEL + TAIL + "run 200\nrun 100\n" + DUMP.format("full.dump"))
    _lmp(d, "first", HEAD + "read_data two.data\n" + MODEL + TAIL + "run 200\nwrite_restart r.restart\n")
    # A fresh instance: the plugin loaded, the restart read (the bond style and its
    # coefficients come from it; settings() is not called), and on.
    second = _lmp(d, "second", HEAD + "read_restart r.restart\npair_style zero 1e-3\npair_coeff * *\n" + TAIL
                  + "run 100\n" + DUMP.format("second.dump"))
    assert _atoms(d / "full.dump") == _atoms(d / "second.dump")
    energy = [line.split() for line in (d / "log.full").read_text().splitlines() if line.split()[:1] == ["300"]]
    assert energy and energy[-1][1] in second  # the bond's stored energy at step 300, to every digit
    assert float(energy[-1][1]) > 0.0


def test_write_data_keeps_the_coefficients_and_says_what_it_cannot_keep(tmp_path):
    d = _folder(tmp_path)
    out = _lmp(d, "write", HEAD + "read_data two.data\n" + MODEL + TAIL + "run 100\nwrite_data out.data\n")
    assert "write_data keeps the musen/elastic coefficients but not the bonds' state" in out
    text = (d / "out.data").read_text()
    coeffs = text.split("Bond Coeffs # musen/elastic")[1].strip().splitlines()[0].split()
    assert [float(v) for v in coeffs[1:]] == [4e8, 1.5e8, 2e-4, 5e-4, 1e12, 1e12]
    # and the data file runs again, without a bond_coeff line of its own (the bond style
    # given before read_data: its internal fixes come at the first run)
    _lmp(d, "again", HEAD + "pair_style zero 1e-3\nbond_style musen/elastic\nread_data out.data\n" + TAIL + "run 10\n")
