"""Read what a deck wrote and turn it into the tool's CSV files (the run folder's records).

The deck itself records (so a kept deck run by plain ``lmp`` or ``mpiexec -n N lmp``
leaves the same raw files):

``force.txt``          a compression's ``fix print``: step time displacement deformation
                       force_top force_bottom bonds_intact (SI units; compressive load positive)
``impact.txt``         an impact's ``fix print``: step time force_target target_contacts
                       kinetic_energy rotational_energy bonds_intact
``broken_bonds.txt``   ``dump local`` of ``store/local``: step id1 id2 of each broken bond
``final.dump``         an impact's last state of every sphere

From them this module writes ``force.csv``
(``time,displacement,deformation,force_top,force_bottom,bonds_intact``), ``impact.csv``
(:data:`IMPACT_COLUMNS`), ``final_state.csv`` (:data:`FINAL_COLUMNS`) and
``broken_bonds.csv`` (``time,i,j`` with the ids of particles.csv, ``i < j``).
Chunked runs may print a boundary step twice; a step is kept once (the last print), a
broken bond once (its first record).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wrapper.errors import DataError
from wrapper.fileio import fmt, write_text_atomic

FORCE_RAW = "force.txt"
BROKEN_RAW = "broken_bonds.txt"
FORCE_CSV = "force.csv"
BROKEN_CSV = "broken_bonds.csv"
FORCE_COLUMNS = ("time", "displacement", "deformation", "force_top", "force_bottom", "bonds_intact")
BROKEN_COLUMNS = ("time", "i", "j")


@dataclass(frozen=True)
class ForceCurve:
    """Samples of a compression, sorted by step (SI units: s, m, -, N, N, count)."""

    step: np.ndarray
    time: np.ndarray
    displacement: np.ndarray
    deformation: np.ndarray
    force_top: np.ndarray
    force_bottom: np.ndarray
    bonds_intact: np.ndarray

    def __len__(self) -> int:
        return len(self.step)

    @property
    def timestep(self) -> float:
        """The constant time step [s] the samples imply (time / step)."""
        k = int(np.argmax(self.step))
        if self.step[k] <= 0:
            raise DataError("force curve has no sample after step 0")
        return float(self.time[k] / self.step[k])


@dataclass(frozen=True)
class BrokenBonds:
    """Broken bonds: step and time [s] of the break and the two particles.csv ids (i < j)."""

    step: np.ndarray
    time: np.ndarray
    i: np.ndarray
    j: np.ndarray

    def __len__(self) -> int:
        return len(self.step)


FORCE_RAW_COLUMNS = ("step", "time", "displacement", "deformation", "force_top", "force_bottom", "bonds_intact")
BROKEN_RAW_COLUMNS = ("step", "id1", "id2")


def _check_finite(path: Path, number: int, names: tuple[str, ...], values: list[float]) -> None:
    """Refuse a NaN or an infinity in line ``number`` of ``path`` (columns ``names``),
    naming the line, the sample's time where it has one and the column."""
    for name, value in zip(names, values):
        if not math.isfinite(value):
            time = dict(zip(names, values)).get("time")
            at = f" (time {time:.6g} s)" if time is not None and math.isfinite(time) else ""
            raise DataError(f"{path}: line {number}{at} holds a non-finite number: {name} = {value}")


def _row(path: Path, number: int, parts: list[str], names: tuple[str, ...]) -> list[float]:
    """Line ``number`` of ``path`` split into ``parts``: as many numbers as ``names``, all
    finite, else DataError naming the line."""
    if len(parts) != len(names):
        raise DataError(f"{path}: line {number} has {len(parts)} fields, expected {len(names)}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise DataError(f"{path}: line {number} is not numeric") from None
    _check_finite(path, number, names, values)
    return values


def _load_rows(path: Path, names: tuple[str, ...]) -> np.ndarray:
    if not path.is_file():
        raise DataError(f"{path} is missing")
    ncols = len(names)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise DataError(f"{path} is corrupt: not UTF-8 text") from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        rows.append(_row(path, number, line.split(), names))
    return np.array(rows, dtype=float).reshape(-1, ncols)


def read_table(path: Path, columns: tuple[str, ...], *, what: str = "row") -> np.ndarray:
    """A CSV file this tool wrote (header ``columns``, numbers only) as an (n, k) array;
    a missing file, another header, no row, a malformed or a non-finite number raise
    :class:`~wrapper.errors.DataError` naming the line (and the sample's time)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path} is missing")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise DataError(f"{path} is corrupt: not UTF-8 text") from None
    if not lines or tuple(c.strip() for c in lines[0].split(",")) != columns:
        raise DataError(f"{path}: header must be {','.join(columns)}")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        rows.append(_row(path, number, line.split(","), columns))
    if not rows and what:
        raise DataError(f"{path} holds no {what} (only its header)")
    return np.array(rows, dtype=float).reshape(-1, len(columns))


#: Below this many free bytes a file system counts as full (a sample line is ~100 bytes,
#: but LAMMPS buffers its output and a nearly full disk loses whole blocks).
DISK_FULL_BYTES = 1 << 20


def disk_full_hint(folder: Path) -> str:
    """``": the disk holding F is full (N bytes free)"`` when it is: what an empty output
    of LAMMPS means then (LAMMPS does not report a failed write), else ``""``."""
    import shutil

    try:
        free = shutil.disk_usage(Path(folder)).free
    except OSError:
        return ""
    if free >= DISK_FULL_BYTES:
        return ""
    return f": the disk holding {Path(folder).resolve().parent} is full ({free:,} bytes free), so LAMMPS could not write it"


def read_force_csv(folder: Path) -> np.ndarray:
    """``force.csv`` of ``folder`` as an (n, 6) array of FORCE_COLUMNS, checked."""
    return read_table(Path(folder) / FORCE_CSV, FORCE_COLUMNS, what="sample")


def read_broken_csv(folder: Path) -> np.ndarray:
    """``broken_bonds.csv`` of ``folder`` as an (n, 3) array of BROKEN_COLUMNS (no row:
    no bond broke), checked."""
    return read_table(Path(folder) / BROKEN_CSV, BROKEN_COLUMNS, what="")


def read_force_raw(folder: Path) -> ForceCurve:
    data = _load_rows(Path(folder) / FORCE_RAW, FORCE_RAW_COLUMNS)
    if len(data) == 0:
        raise DataError(f"{Path(folder) / FORCE_RAW} holds no sample{disk_full_hint(folder)}")
    # Keep the last print of each step, in step order.
    step = data[:, 0].astype(np.int64)
    order = np.lexsort((np.arange(len(step)), step))
    step_sorted = step[order]
    last = np.append(step_sorted[1:] != step_sorted[:-1], True)
    data = data[order][last]
    return ForceCurve(
        step=data[:, 0].astype(np.int64),
        time=data[:, 1],
        displacement=data[:, 2],
        deformation=data[:, 3],
        force_top=data[:, 4],
        force_bottom=data[:, 5],
        bonds_intact=data[:, 6].astype(np.int64),
    )


def read_broken_raw(folder: Path, timestep: float) -> BrokenBonds:
    path = Path(folder) / BROKEN_RAW
    data = _load_rows(path, BROKEN_RAW_COLUMNS) if path.exists() else np.empty((0, 3))
    step = data[:, 0].astype(np.int64)
    a, b = data[:, 1].astype(np.int64) - 1, data[:, 2].astype(np.int64) - 1
    i, j = np.minimum(a, b), np.maximum(a, b)
    order = np.lexsort((j, i, step))
    step, i, j = step[order], i[order], j[order]
    _, first = np.unique(np.stack([i, j], axis=1), axis=0, return_index=True)
    keep = np.sort(first)
    step, i, j = step[keep], i[keep], j[keep]
    return BrokenBonds(step=step, time=step * timestep, i=i, j=j)


def write_csvs(folder: Path) -> tuple[ForceCurve, BrokenBonds]:
    """Parse the raw files of ``folder`` and write force.csv and broken_bonds.csv there."""
    folder = Path(folder)
    curve = read_force_raw(folder)
    broken = read_broken_raw(folder, curve.timestep)
    lines = [",".join(FORCE_COLUMNS)]
    for k in range(len(curve)):
        lines.append(
            f"{fmt(curve.time[k])},{fmt(curve.displacement[k])},{fmt(curve.deformation[k])},"
            f"{fmt(curve.force_top[k])},{fmt(curve.force_bottom[k])},{int(curve.bonds_intact[k])}"
        )
    write_text_atomic(folder / FORCE_CSV, "\n".join(lines) + "\n")
    write_broken_csv(folder, broken)
    return curve, broken


def write_broken_csv(folder: Path, broken: BrokenBonds) -> None:
    """broken_bonds.csv: ``time,i,j`` (s; ids of particles.csv, i < j), one row per bond."""
    lines = [",".join(BROKEN_COLUMNS)]
    lines += [f"{fmt(t)},{a},{b}" for t, a, b in zip(broken.time, broken.i, broken.j)]
    write_text_atomic(Path(folder) / BROKEN_CSV, "\n".join(lines) + "\n")


IMPACT_RAW = "impact.txt"
IMPACT_CSV = "impact.csv"
FINAL_DUMP = "final.dump"
FINAL_CSV = "final_state.csv"
IMPACT_COLUMNS = ("time", "force_target", "target_contacts", "kinetic_energy", "rotational_energy", "bonds_intact")
FINAL_COLUMNS = ("id", "radius", "mass", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz")


def write_impact_csvs(folder: Path, timestep: float) -> None:
    """impact.txt -> impact.csv, broken_bonds.txt -> broken_bonds.csv, final.dump ->
    final_state.csv (ids of particles.csv: atom id - 1)."""
    folder = Path(folder)
    rows = np.loadtxt(folder / IMPACT_RAW, comments="#", ndmin=2)
    lines = [",".join(IMPACT_COLUMNS)]
    for r in rows:
        lines.append(f"{fmt(float(r[1]))},{fmt(float(r[2]))},{int(round(r[3]))},{fmt(float(r[4]))},"
                     f"{fmt(float(r[5]))},{int(round(r[6]))}")
    write_text_atomic(folder / IMPACT_CSV, "\n".join(lines) + "\n")
    write_broken_csv(folder, read_broken_raw(folder, timestep))
    dump = (folder / FINAL_DUMP).read_text().splitlines()
    start = next(k for k, line in enumerate(dump) if line.startswith("ITEM: ATOMS")) + 1
    state = np.array([[float(v) for v in line.split()] for line in dump[start:]])
    state = state[np.argsort(state[:, 0])]
    lines = [",".join(FINAL_COLUMNS)]
    for r in state:
        # id type radius mass x y z vx vy vz wx wy wz -> without the type, ids from 0
        lines.append(",".join([str(int(r[0]) - 1)] + [fmt(float(v)) for v in r[2:]]))
    write_text_atomic(folder / FINAL_CSV, "\n".join(lines) + "\n")
