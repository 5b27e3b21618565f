"""``agglomerate.data``: the spheres and bonds of a run in the test's frame, written and read.

Every run folder holds it, whatever engine ran it (the LAMMPS deck reads it; a MUSEN run
folder gets the same file), and the analysis reads the spheres' positions in the test's
frame from it. The format is LAMMPS's data file for ``atom_style bpm/sphere``: atom ids
are particles.csv ids + 1, type 1 the large spheres and 2 the others, bond k has type k.
SI units.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wrapper.errors import DataError
from wrapper.fileio import fmt
from wrapper.microstructure.agglomerate import Agglomerate

DATA_NAME = "agglomerate.data"


def large_radius(agg: Agglomerate) -> float:
    """The radius of atom type 1 [m]: the paper's r1, or the largest sphere of a general model."""
    return agg.parameters.r_large if agg.parameters is not None else float(agg.radii.max())


def data_box(agg: Agglomerate, positions: np.ndarray, z_low: float, z_high: float) -> np.ndarray:
    """The box [[lo, hi]] x 3 [m] of a data file: the spheres' lateral reach and ``z_low``..
    ``z_high`` (platens or target) with two largest radii to spare (``boundary m`` grows
    it as spheres move)."""
    radii = agg.radii
    r_max = float(radii.max())
    reach = float(np.max(np.abs(positions[:, :2]) + radii[:, None])) + 2 * r_max
    return np.array([[-reach, reach], [-reach, reach], [z_low - 2 * r_max, z_high + 2 * r_max]])


def data_file(positions: np.ndarray, radii: np.ndarray, bonds: np.ndarray, density: float,
              r_large: float, box: np.ndarray, velocities: np.ndarray | None = None,
              angular_velocities: np.ndarray | None = None) -> str:
    """LAMMPS data file (``atom_style bpm/sphere``): ``id mol type diameter density x y z``.

    Atom ids are particles.csv ids + 1; type 1 = large, 2 = small; bond k has type k.
    Initial velocities [m/s] and angular velocities [rad/s], if given, go to a
    ``Velocities`` section (``id vx vy vz wx wy wz``).
    """
    n, m = len(radii), len(bonds)
    lines = [
        "coreshell agglomerate (SI units)",
        "",
        f"{n} atoms",
        f"{m} bonds",
        "2 atom types",
        f"{m} bond types",
        "",
        f"{fmt(box[0, 0])} {fmt(box[0, 1])} xlo xhi",
        f"{fmt(box[1, 0])} {fmt(box[1, 1])} ylo yhi",
        f"{fmt(box[2, 0])} {fmt(box[2, 1])} zlo zhi",
        "",
        "Atoms # bpm/sphere",
        "",
    ]
    for k in range(n):
        kind = 1 if radii[k] == r_large else 2
        x, y, z = positions[k]
        lines.append(f"{k + 1} 1 {kind} {fmt(2 * radii[k])} {fmt(density)} {fmt(x)} {fmt(y)} {fmt(z)}")
    if velocities is not None or angular_velocities is not None:
        vel = np.zeros((n, 3)) if velocities is None else np.asarray(velocities, dtype=float)
        ang = np.zeros((n, 3)) if angular_velocities is None else np.asarray(angular_velocities, dtype=float)
        lines += ["", "Velocities", ""]
        lines += [f"{k + 1} " + " ".join(fmt(c) for c in (*vel[k], *ang[k])) for k in range(n)]
    if m:
        lines += ["", "Bonds", ""]
        lines += [f"{k + 1} {k + 1} {i + 1} {j + 1}" for k, (i, j) in enumerate(bonds)]
    return "\n".join(lines) + "\n"


def agglomerate_data(agg: Agglomerate, positions: np.ndarray, density: float, z_low: float, z_high: float,
                     velocities: np.ndarray | None = None, angular_velocities: np.ndarray | None = None) -> str:
    """The data file of ``agg`` at ``positions`` (the test's frame), its box reaching from
    ``z_low`` to ``z_high`` [m] (platens or target)."""
    return data_file(positions, agg.radii, agg.bonds, density, large_radius(agg),
                     data_box(agg, positions, z_low, z_high), velocities, angular_velocities)


@dataclass(frozen=True)
class DataFileContents:
    """Spheres and bonds of a coreshell LAMMPS data file (ids shifted to start at 0)."""

    radii: np.ndarray  # m, in atom-id order
    positions: np.ndarray  # m, in the compression frame
    bonds: np.ndarray  # (m, 2), i < j


def read_data_file(path: Path) -> DataFileContents:
    """Read ``agglomerate.data`` (``Atoms # bpm/sphere`` and ``Bonds`` sections)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path} is missing")
    lines = path.read_text(encoding="utf-8").splitlines()

    def section(title: str) -> list[str]:
        try:
            start = next(k for k, line in enumerate(lines) if line.split("#")[0].strip() == title)
        except StopIteration:
            return []
        body = []
        for line in lines[start + 2:]:
            if not line.strip():
                break
            body.append(line)
        return body

    try:
        atoms = np.array([[float(v) for v in line.split()[:8]] for line in section("Atoms")])
        bond_rows = np.array([[int(v) for v in line.split()[:4]] for line in section("Bonds")], dtype=np.int64)
    except ValueError as exc:
        raise DataError(f"{path}: {exc}") from None
    if atoms.ndim != 2 or atoms.shape[1] != 8:
        raise DataError(f"{path}: no Atoms section in bpm/sphere format")
    order = np.argsort(atoms[:, 0])
    atoms = atoms[order]
    if not np.array_equal(atoms[:, 0], np.arange(1, len(atoms) + 1)):
        raise DataError(f"{path}: atom ids must be 1..N")
    bonds = bond_rows.reshape(-1, 4)[:, 2:] - 1
    if bonds.size and (bonds.min() < 0 or bonds.max() >= len(atoms)):
        raise DataError(f"{path}: a bond names an unknown atom")
    return DataFileContents(
        radii=atoms[:, 3] / 2.0,
        positions=atoms[:, 5:8].copy(),
        bonds=np.sort(bonds, axis=1),
    )
