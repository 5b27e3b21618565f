"""Read what a deck wrote and turn it into the tool's CSV files (the run folder's records).

The deck itself records (so a kept deck run by plain ``lmp`` or ``mpiexec -n N lmp``
leaves the same raw files):

``force.txt``          a compression's ``fix print``: step time displacement deformation
                       force_top force_bottom bonds_intact (SI units; compressive load positive)
``impact.txt``         an impact's ``fix print``: step time force_target target_contacts
                       kinetic_energy rotational_energy bonds_intact
``broken_bonds.txt``   ``dump local`` of ``store/local``: step id1 id2 of each broken bond,
                       and with MUSEN's bond (``musen/elastic``) its mode (1 normal, 2
                       shear, 3 both) and the two criteria's stresses [Pa]
``final.dump``         an impact's last state of every sphere

From them this module writes ``force.csv``
(``time,displacement,deformation,force_top,force_bottom,bonds_intact``), ``impact.csv``
(:data:`IMPACT_COLUMNS`), ``final_state.csv`` (:data:`FINAL_COLUMNS`) and
``broken_bonds.csv``: ``time,i,j,mode,normal_stress,tangential_stress,region_i,region_j``,
one row per broken bond in the order it broke:

``time``               when it broke [s]
``i``, ``j``           the ids of its two spheres in particles.csv, ``i < j``
``mode``               the criterion of MUSEN's bond that broke it: ``normal`` (the normal
                       stress with bending reached the normal strength), ``shear`` (the
                       shear stress with torsion reached the tangential strength), ``both``
                       (both in the same step); empty where the bond model does not say
                       (LAMMPS's ``bpm/rotational``, MUSEN's own runs, folders from before)
``normal_stress``      s |F_n|/A + |M_t| D/(2 I) at that step [Pa] (s = -1 in compression)
``tangential_stress``  |F_t|/A + |M_n| D/(4 I) at that step [Pa]; both empty where ``mode`` is
``region_i``, ``region_j``  the regions of spheres i and j in particles.csv (``core``,
                       ``shell`` or ``shell<k>``); empty where the agglomerate is unknown

Older folders hold ``time,i,j`` only; they are read with the other columns empty.
Chunked runs may print a boundary step twice; a step is kept once (the last print), a
broken bond once (its first record).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wrapper.errors import DataError
from wrapper.fileio import fmt, fmt_all, write_text_atomic

FORCE_RAW = "force.txt"
BROKEN_RAW = "broken_bonds.txt"
FORCE_CSV = "force.csv"
BROKEN_CSV = "broken_bonds.csv"
FORCE_COLUMNS = ("time", "displacement", "deformation", "force_top", "force_bottom", "bonds_intact")
BROKEN_COLUMNS = ("time", "i", "j", "mode", "normal_stress", "tangential_stress", "region_i", "region_j")
#: The columns of broken_bonds.csv before the failure modes (read as well).
BROKEN_COLUMNS_V1 = ("time", "i", "j")
#: The mode codes of the plugin's broken-bond record (its 4th column: which of MUSEN's
#: criteria held, bits 1 normal and 2 shear) and their names; 0: not recorded.
MODE_NAMES = {0: "", 1: "normal", 2: "shear", 3: "both"}
MODE_CODES = {name: code for code, name in MODE_NAMES.items()}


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
    """Broken bonds: step and time [s] of the break and the two particles.csv ids (i < j);
    how each broke where the bond model records it: ``mode`` (codes of MODE_NAMES, 0 not
    recorded) and the stresses of MUSEN's two criteria [Pa] (NaN not recorded); and the
    regions of its spheres (``region_i``, ``region_j``: particles.csv names, "" unknown).
    Left out, the last five are unknown."""

    step: np.ndarray
    time: np.ndarray
    i: np.ndarray
    j: np.ndarray
    mode: np.ndarray | None = None
    normal_stress: np.ndarray | None = None
    tangential_stress: np.ndarray | None = None
    region_i: np.ndarray | None = None
    region_j: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.step)
        unknown = {"mode": np.zeros(n, dtype=np.int64), "normal_stress": np.full(n, np.nan),
                   "tangential_stress": np.full(n, np.nan), "region_i": np.full(n, "", dtype=object),
                   "region_j": np.full(n, "", dtype=object)}
        for name, empty in unknown.items():
            value = getattr(self, name)
            value = empty if value is None else np.asarray(value, dtype=empty.dtype)
            if len(value) != n:
                raise ValueError(f"BrokenBonds.{name} has {len(value)} entries for {n} bonds")
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return len(self.step)

    @property
    def mode_names(self) -> np.ndarray:
        """``mode`` as names: ``normal``, ``shear``, ``both``, "" where not recorded."""
        return np.array([MODE_NAMES[int(m)] for m in self.mode], dtype=object)

    def with_regions(self, regions) -> "BrokenBonds":
        """The same bonds with the regions of their spheres from ``regions`` (the region
        name of every particles.csv id, in id order)."""
        names = np.asarray(list(regions), dtype=object)
        if len(self) and max(int(self.i.max()), int(self.j.max())) >= len(names):
            raise DataError(f"a broken bond names sphere {max(int(self.i.max()), int(self.j.max()))}, beyond the "
                            f"{len(names)} spheres whose regions are known")
        return dataclasses.replace(self, region_i=names[self.i], region_j=names[self.j])


FORCE_RAW_COLUMNS = ("step", "time", "displacement", "deformation", "force_top", "force_bottom", "bonds_intact")
BROKEN_RAW_COLUMNS = ("step", "id1", "id2")
#: The record of MUSEN's bond (plugin musen/elastic): besides, the mode code and the
#: normal and tangential stress of its criteria [Pa].
BROKEN_RAW_MODE_COLUMNS = ("step", "id1", "id2", "mode", "normal_stress", "tangential_stress")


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


@dataclass(frozen=True)
class BrokenCsv:
    """``broken_bonds.csv`` as read (its columns; those an older file lacks: "" or NaN)."""

    time: np.ndarray  # s
    i: np.ndarray
    j: np.ndarray
    mode: np.ndarray  # names ("" not recorded)
    normal_stress: np.ndarray  # Pa (NaN not recorded)
    tangential_stress: np.ndarray  # Pa
    region_i: np.ndarray  # region names ("" unknown)
    region_j: np.ndarray

    def __len__(self) -> int:
        return len(self.time)

    def frame(self):
        """As a pandas DataFrame with the columns BROKEN_COLUMNS."""
        import pandas as pd

        return pd.DataFrame({name: getattr(self, name) for name in BROKEN_COLUMNS})


def region_names(agg) -> list[str]:
    """The region of every sphere of the agglomerate ``agg`` as particles.csv names it
    (``core``, ``shell``, ``shell<k>``), in id order."""
    from wrapper.microstructure.model import region_name

    n_regions = len(agg.model.bounds())
    return [region_name(int(g), n_regions) for g in agg.region]


def read_particle_regions(folder: Path) -> tuple[np.ndarray, list[str]]:
    """The radii [m] and region names of the spheres in ``folder``'s particles.csv, in id
    order, without reading the rest of the agglomerate: its header, ids 0, 1, 2, ..., the
    radii numbers and the regions region names, else :class:`~wrapper.errors.DataError`."""
    import csv

    from wrapper.microstructure.io import PARTICLE_COLUMNS
    from wrapper.microstructure.model import region_index

    path = Path(folder) / "particles.csv"
    if not path.is_file():
        raise DataError(f"{path} is missing")
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows or tuple(rows[0]) != PARTICLE_COLUMNS:
        raise DataError(f"{path}: header must be {','.join(PARTICLE_COLUMNS)}")
    rows = rows[1:]
    if [row[0] if row else "" for row in rows] != [str(k) for k in range(len(rows))]:
        raise DataError(f"{path}: ids must run 0, 1, 2, ... in order")
    radii, regions = [], []
    for number, row in enumerate(rows, start=2):
        if len(row) != len(PARTICLE_COLUMNS):
            raise DataError(f"{path}: line {number} has {len(row)} fields, expected {len(PARTICLE_COLUMNS)}")
        try:
            radii.append(float(row[4]))
            region_index(row[5])
        except ValueError:
            raise DataError(f"{path}: line {number}: radius must be a number and region core, shell or "
                            f"shell<k>") from None
        regions.append(row[5])
    return np.array(radii, dtype=float), regions


def _region_field(path: Path, number: int, name: str, text: str) -> str:
    from wrapper.microstructure.model import region_index

    if text:
        try:
            region_index(text)
        except ValueError:
            raise DataError(f"{path}: line {number}: {name} must be core, shell, shell<k> or empty, "
                            f"got {text!r}") from None
    return text


def read_broken_csv(folder: Path) -> BrokenCsv:
    """``broken_bonds.csv`` of ``folder`` (no row: no bond broke), checked: the header
    BROKEN_COLUMNS (or BROKEN_COLUMNS_V1 of older folders, read with the failure modes and
    regions empty), every time and id a finite number, every mode one of MODE_NAMES, every
    stress a finite number or empty (empty exactly where the mode is), every region a
    region name or empty; else :class:`~wrapper.errors.DataError` naming the line."""
    path = Path(folder) / BROKEN_CSV
    if not path.is_file():
        raise DataError(f"{path} is missing")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise DataError(f"{path} is corrupt: not UTF-8 text") from None
    header = tuple(c.strip() for c in lines[0].split(",")) if lines else ()
    if header not in (BROKEN_COLUMNS, BROKEN_COLUMNS_V1):
        raise DataError(f"{path}: header must be {','.join(BROKEN_COLUMNS)} (or {','.join(BROKEN_COLUMNS_V1)} "
                        f"of older run folders)")
    numbers, modes, stresses, regions = [], [], [], []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = [p.strip() for p in line.split(",")]
        if len(parts) != len(header):
            raise DataError(f"{path}: line {number} has {len(parts)} fields, expected {len(header)}")
        numbers.append(_row(path, number, parts[:3], BROKEN_COLUMNS_V1))
        if header == BROKEN_COLUMNS_V1:
            modes.append("")
            stresses.append([math.nan, math.nan])
            regions.append(["", ""])
            continue
        mode = parts[3]
        if mode not in MODE_CODES:
            raise DataError(f"{path}: line {number}: mode must be normal, shear, both or empty, got {mode!r}")
        if bool(mode) != bool(parts[4]) or bool(mode) != bool(parts[5]):
            raise DataError(f"{path}: line {number}: the stresses must be given exactly where the mode is")
        modes.append(mode)
        stresses.append(_row(path, number, parts[4:6], BROKEN_COLUMNS[4:6]) if mode else [math.nan, math.nan])
        regions.append([_region_field(path, number, name, text)
                        for name, text in zip(BROKEN_COLUMNS[6:], parts[6:8])])
    values = np.array(numbers, dtype=float).reshape(-1, 3)
    stress = np.array(stresses, dtype=float).reshape(-1, 2)
    region = np.array(regions, dtype=object).reshape(-1, 2)
    return BrokenCsv(time=values[:, 0], i=values[:, 1].astype(np.int64), j=values[:, 2].astype(np.int64),
                     mode=np.array(modes, dtype=object), normal_stress=stress[:, 0], tangential_stress=stress[:, 1],
                     region_i=region[:, 0], region_j=region[:, 1])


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


def _broken_raw_rows(path: Path) -> np.ndarray:
    """The rows of a broken-bond record: (n, 3) of BROKEN_RAW_COLUMNS, or (n, 6) of
    BROKEN_RAW_MODE_COLUMNS (MUSEN's bond), whichever the file's first row has; every row
    must have as many."""
    if not path.exists():
        return np.empty((0, 3))
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise DataError(f"{path} is corrupt: not UTF-8 text") from None
    first = next((line.split() for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")),
                 None)
    names = BROKEN_RAW_MODE_COLUMNS if first is not None and len(first) == len(BROKEN_RAW_MODE_COLUMNS) \
        else BROKEN_RAW_COLUMNS
    data = _load_rows(path, names)
    if names is BROKEN_RAW_MODE_COLUMNS and len(data):
        bad = ~np.isin(data[:, 3], [1.0, 2.0, 3.0])
        if bad.any():
            raise DataError(f"{path}: a broken bond's mode must be 1 (normal), 2 (shear) or 3 (both), got "
                            f"{data[bad][0, 3]:g}")
    return data


def read_broken_raw(folder: Path, timestep: float, regions=None) -> BrokenBonds:
    """``broken_bonds.txt`` of ``folder`` (none: no bond broke) as :class:`BrokenBonds`,
    each bond once (its first record), in the order they broke; the time of a step is
    ``step * timestep`` [s]. ``regions``: the region name of every particles.csv id, for
    the regions of the broken bonds' spheres (None: unknown)."""
    data = _broken_raw_rows(Path(folder) / BROKEN_RAW)
    step = data[:, 0].astype(np.int64)
    a, b = data[:, 1].astype(np.int64) - 1, data[:, 2].astype(np.int64) - 1
    i, j = np.minimum(a, b), np.maximum(a, b)
    order = np.lexsort((j, i, step))
    _, first = np.unique(np.stack([i[order], j[order]], axis=1), axis=0, return_index=True)
    keep = order[np.sort(first)]
    step, i, j = step[keep], i[keep], j[keep]
    extra = {}
    if data.shape[1] == len(BROKEN_RAW_MODE_COLUMNS):
        extra = dict(mode=data[keep, 3].astype(np.int64), normal_stress=data[keep, 4], tangential_stress=data[keep, 5])
    broken = BrokenBonds(step=step, time=step * timestep, i=i, j=j, **extra)
    return broken if regions is None else broken.with_regions(regions)


def write_csvs(folder: Path, regions=None) -> tuple[ForceCurve, BrokenBonds]:
    """Parse the raw files of ``folder`` and write force.csv and broken_bonds.csv there
    (``regions``: as :func:`read_broken_raw`; energy.csv: :mod:`wrapper.run.energy`)."""
    folder = Path(folder)
    curve = read_force_raw(folder)
    broken = read_broken_raw(folder, curve.timestep, regions)
    texts = [fmt_all(column)
             for column in (curve.time, curve.displacement, curve.deformation, curve.force_top, curve.force_bottom)]
    texts.append([str(int(v)) for v in np.asarray(curve.bonds_intact).tolist()])
    lines = [",".join(FORCE_COLUMNS)] + [",".join(row) for row in zip(*texts)]
    write_text_atomic(folder / FORCE_CSV, "\n".join(lines) + "\n")
    write_broken_csv(folder, broken)
    return curve, broken


def write_broken_csv(folder: Path, broken: BrokenBonds) -> None:
    """broken_bonds.csv (BROKEN_COLUMNS, see the module docstring), one row per bond."""
    lines = [",".join(BROKEN_COLUMNS)]
    for t, a, b, mode, sn, st, ra, rb in zip(broken.time, broken.i, broken.j, broken.mode, broken.normal_stress,
                                             broken.tangential_stress, broken.region_i, broken.region_j):
        stresses = f"{fmt(sn)},{fmt(st)}" if mode else ","
        lines.append(f"{fmt(t)},{a},{b},{MODE_NAMES[int(mode)]},{stresses},{ra},{rb}")
    write_text_atomic(Path(folder) / BROKEN_CSV, "\n".join(lines) + "\n")


IMPACT_RAW = "impact.txt"
IMPACT_CSV = "impact.csv"
FINAL_DUMP = "final.dump"
FINAL_CSV = "final_state.csv"
IMPACT_COLUMNS = ("time", "force_target", "target_contacts", "kinetic_energy", "rotational_energy", "bonds_intact")
FINAL_COLUMNS = ("id", "radius", "mass", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz")


def write_impact_csvs(folder: Path, timestep: float, regions=None) -> None:
    """impact.txt -> impact.csv, broken_bonds.txt -> broken_bonds.csv (``regions``: the
    region of every sphere, for its region columns), final.dump -> final_state.csv (ids of
    particles.csv: atom id - 1)."""
    folder = Path(folder)
    rows = np.loadtxt(folder / IMPACT_RAW, comments="#", ndmin=2)
    lines = [",".join(IMPACT_COLUMNS)]
    for r in rows:
        lines.append(f"{fmt(float(r[1]))},{fmt(float(r[2]))},{int(round(r[3]))},{fmt(float(r[4]))},"
                     f"{fmt(float(r[5]))},{int(round(r[6]))}")
    write_text_atomic(folder / IMPACT_CSV, "\n".join(lines) + "\n")
    write_broken_csv(folder, read_broken_raw(folder, timestep, regions))
    dump = (folder / FINAL_DUMP).read_text().splitlines()
    start = next(k for k, line in enumerate(dump) if line.startswith("ITEM: ATOMS")) + 1
    state = np.array([[float(v) for v in line.split()] for line in dump[start:]])
    state = state[np.argsort(state[:, 0])]
    lines = [",".join(FINAL_COLUMNS)]
    for r in state:
        # id type radius mass x y z vx vy vz wx wy wz -> without the type, ids from 0
        lines.append(",".join([str(int(r[0]) - 1)] + [fmt(float(v)) for v in r[2:]]))
    write_text_atomic(folder / FINAL_CSV, "\n".join(lines) + "\n")
