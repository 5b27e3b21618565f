"""Small agglomerates for the LAMMPS tests (seconds per run)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from wrapper.microstructure.agglomerate import CORE, SHELL, Agglomerate
from wrapper.microstructure.bonds import bond_volume
from wrapper.microstructure.parameters import AgglomerateParameters, PackingSettings

#: A study of two SMALL-sized agglomerates (m_C = 0.3 and 0.7), two directions each, at a
#: fast platen: four short runs (the campaign and progress tests).
TINY_STUDY = """
[study]
name = "tiny"
seed = 7
agglomerates = 1
directions = 2

[agglomerate]
radius = 0.6e-3
r_large = 0.16e-3
r_small = 0.08e-3
core_mixing = [0.3, 0.7]

[compression]
speed = 2.0
max_deformation = {max_deformation}
"""

#: About 150 spheres: radius 0.6 mm with spheres of 0.16 and 0.08 mm.
SMALL = AgglomerateParameters(radius=0.6e-3, r_large=0.16e-3, r_small=0.08e-3, core_mixing=0.7)


def four_spheres() -> Agglomerate:
    """A hand-made agglomerate: a chain of four spheres along a slanted line, three bonds."""
    params = AgglomerateParameters(radius=1e-3, r_large=0.2e-3, r_small=0.1e-3, core_mixing=0.7)
    positions = np.array(
        [[-0.45e-3, 0.05e-3, -0.1e-3], [-0.1e-3, 0.0, 0.05e-3], [0.24e-3, 0.02e-3, 0.1e-3], [0.55e-3, -0.03e-3, 0.0]]
    )
    radii = np.array([0.2e-3, 0.1e-3, 0.2e-3, 0.1e-3])
    bonds = np.array([[0, 1], [1, 2], [2, 3]])
    lengths = np.linalg.norm(positions[bonds[:, 0]] - positions[bonds[:, 1]], axis=1)
    bond_radii = 0.4 * np.minimum(radii[bonds[:, 0]], radii[bonds[:, 1]])
    return Agglomerate(
        positions=positions,
        radii=radii,
        region=np.array([CORE, CORE, SHELL, SHELL], dtype=np.int8),
        bonds=bonds,
        bond_radii=bond_radii,
        bond_lengths=lengths,
        bond_volumes=bond_volume(lengths, radii[bonds[:, 0]], radii[bonds[:, 1]], bond_radii),
        parameters=params,
        packing=PackingSettings(),
        core_radius=params.resolved_core_radius(),
        threshold=None,
        seed=0,
    )


#: The head of a hand-written deck that loads the compiled models (the plugin beside it).
PLUGIN_HEAD = "plugin load ./musen_plugin.so\nunits si\natom_style bpm/sphere\nnewton on off\ncomm_modify vel yes\n"


def bpm_data(atoms, bonds=(), velocities=(), extra_bonds: int = 0) -> str:
    """A LAMMPS data file for ``atom_style bpm/sphere`` in SI units, box +-1 cm: ``atoms`` as
    (diameter [m], x, y, z [m]) of glass (2500 kg/m^3), ``bonds`` as (id1, id2) of type 1,
    ``velocities`` per atom as (vx, vy, vz [m/s], wx, wy, wz [1/s])."""
    lines = ["hand-made", "", f"{len(atoms)} atoms", f"{len(bonds)} bonds", "1 atom types", "1 bond types"]
    if extra_bonds:
        lines.append(f"{extra_bonds} extra bond per atom")
    lines += ["", "-0.01 0.01 xlo xhi", "-0.01 0.01 ylo yhi", "-0.01 0.01 zlo zhi", "", "Atoms # bpm/sphere", ""]
    lines += [f"{k} 1 1 {d!r} 2500 {x!r} {y!r} {z!r}" for k, (d, x, y, z) in enumerate(atoms, 1)]
    if velocities:
        lines += ["", "Velocities", ""]
        lines += [f"{k} " + " ".join(repr(float(v)) for v in row) for k, row in enumerate(velocities, 1)]
    if bonds:
        lines += ["", "Bonds", ""]
        lines += [f"{k} 1 {i} {j}" for k, (i, j) in enumerate(bonds, 1)]
    return "\n".join(lines) + "\n"


def plugin_folder(folder, data_name: str, data: str):
    """``folder`` with the data file and a copy of the compiled models' library in it."""
    import shutil
    from pathlib import Path

    from wrapper.run.lammps import plugin_build

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / data_name).write_text(data)
    shutil.copy(plugin_build.plugin_library(), folder / plugin_build.PLUGIN_NAME)
    return folder


class InProcess:
    """A LAMMPS instance of this process (the wheel's Python module) that has loaded the
    compiled models from ``folder`` (a copy of the library put there), its log in
    ``folder/log.lammps``: commands, thermo values and per-atom arrays sorted by atom ID."""

    def __init__(self, folder, name: str = "log.lammps"):
        import shutil
        from pathlib import Path

        from wrapper.run.lammps import plugin_build
        from wrapper.run.lammps.loader import lammps_module

        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        library = self.folder / plugin_build.PLUGIN_NAME
        if not library.exists():
            shutil.copy(plugin_build.plugin_library(), library)
        self.log = self.folder / name
        self.lmp = lammps_module().lammps(cmdargs=["-screen", "none", "-log", str(self.log), "-nocite"])
        self.lmp.command(f"plugin load {library}")

    def __call__(self, text: str) -> "InProcess":
        self.lmp.commands_string(text)
        return self

    def thermo(self, name: str) -> float:
        return self.lmp.get_thermo(name)

    def scalar(self, compute: str) -> float:
        return self.lmp.extract_compute(compute, 0, 0)

    def atoms(self, name: str, width: int = 3) -> np.ndarray:
        """A per-atom property (``x``, ``f``, ``torque`` ...) or ``c_ID``, ordered by atom ID."""
        if name.startswith(("c_", "f_", "v_")):
            data = self.lmp.gather(name, 1, width)
        else:
            data = self.lmp.gather_atoms(name, 1, width)
        return np.array(data[:], dtype=float).reshape(-1, width)

    def local(self, compute: str) -> np.ndarray:
        """A local array (``compute bond/local`` and the like), rows as this rank has them."""
        from lammps import LMP_STYLE_LOCAL, LMP_TYPE_ARRAY

        return np.array(self.lmp.numpy.extract_compute(compute, LMP_STYLE_LOCAL, LMP_TYPE_ARRAY), dtype=float)

    def close(self) -> str:
        """Closes the instance; the log's text."""
        self.lmp.close()
        return self.log.read_text()


#: what a compression writes that two ways of computing it must give to the bit
RAW_FILES = ("force.txt", "energy.txt", "broken_bonds.txt")


def compress_raw(agg_dir, out, env_flag: str, on: bool) -> dict[str, bytes]:
    """``coreshell compress`` of ``agg_dir`` into ``out`` (to 20 %, 1 m/s) in a process with
    the plugin's environment switch ``env_flag`` set to 1 (``on``) or absent; the bytes of
    its RAW_FILES."""
    env = {**os.environ}
    env.pop(env_flag, None)
    if on:
        env[env_flag] = "1"
    subprocess.run([sys.executable, "-m", "wrapper.cli", "compress", str(agg_dir), "--out", str(out),
                    "--max-deformation", "0.2", "--speed", "1.0", "--quiet"], check=True, env=env,
                   capture_output=True, text=True)
    return {name: (out / name).read_bytes() for name in RAW_FILES}
