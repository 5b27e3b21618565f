"""Read what CMUSEN wrote and turn it into a run folder that ``coreshell analyze`` reads:
the MUSEN engine's *read* (``wrapper.run.musen.engine``), and ``import-musen`` for a
MUSEN folder run by hand.

A MUSEN folder (``wrapper.run.musen.scene``) holds after the run

``force_top.csv``, ``force_bottom.csv``  the ``GeometriesAnalyzer`` monitor of each platen:
    ``Time[s]; X[N]; Y[N]; Z[N]; Total[N]``, one row per saving step (not at t = 0), the
    force the spheres exert on the platen (6 significant digits)
``final_bonds.txt`` (or ``.gz``)  the text export of the bonds: ``0 id 1 9 5 i j d L0
    24 t_start t_end 2 t ...``; ``t_end`` is when the bond broke (``1e+300``: intact)
``bondmap.csv``  ``bond_id,i,j``: MUSEN bond id -> particles.csv ids

The run folder gets what a LAMMPS run leaves: ``agglomerate.data`` (the rotated
agglomerate, the deck's data file), the raw ``force.txt`` (``step time displacement
deformation force_top force_bottom bonds_intact``) and ``broken_bonds.txt`` (``step id1
id2``, LAMMPS atom ids = particles.csv id + 1) in the formats of ``wrapper.run.outputs``,
the ``force.csv`` and ``broken_bonds.csv`` made from them, and ``run.json``.

How the numbers are made (SI units):

- step of a monitor row: MUSEN's saving schedule (every k steps, the last row at the end)
  where it fits the printed time (6 digits), else round(t / dt); its time = step x dt;
  a row at step 0 with no load and every bond intact comes first;
- force_top = Z of the upper platen, force_bottom = -Z of the lower one (compressive load
  positive on both, as in the LAMMPS deck);
- displacement = speed x time, deformation = displacement / initial height (less the two
  platen gaps, if any, as in the deck);
- a bond is intact at a sample while its t_end lies after the sample's time (MUSEN's
  activity interval, both times as MUSEN printed them);
- a bond broke at step ceil(t_end / dt), the first step at or after the printed t_end.
  The true t_end lies on the step grid, so this is its step or the next one: for 1.4 % of
  the reference cases' broken bonds it falls after the sample that ``bonds_intact``
  counts them broken at (the reference files were derived this way).
"""

from __future__ import annotations

import csv
import gzip
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wrapper import __version__
from wrapper.deck.geometry import CompressionGeometry, compression_geometry
from wrapper.deck.settings import CompressionSettings, SimulationSettings, unit_direction
from wrapper.errors import DataError
from wrapper.fileio import check_replaceable, fmt, write_text_atomic
from wrapper.identity import code_identity
from wrapper.microstructure.agglomerate import Agglomerate
from wrapper.microstructure.io import read_agglomerate
from wrapper.run.datafile import DATA_NAME, agglomerate_data
from wrapper.run.folder import ANALYSIS_FILES, RUN_JSON, agglomerate_record, build_run_folder
from wrapper.run.musen.scene import (
    ACTIVITY_END,
    BONDMAP_NAME,
    FINAL_BONDS_NAME,
    FORCE_BOTTOM_MONITOR,
    FORCE_TOP_MONITOR,
    musen_end_step,
    musen_steps,
    musen_timing,
)
from wrapper.run.outputs import BROKEN_CSV, BROKEN_RAW, FORCE_CSV, FORCE_RAW, region_names, write_csvs

#: Every file a MUSEN run folder may hold: what a LAMMPS run leaves that the analysis reads.
RUN_FILES = frozenset({DATA_NAME, RUN_JSON, FORCE_RAW, BROKEN_RAW, FORCE_CSV, BROKEN_CSV, *ANALYSIS_FILES})
FORCE_TOP_CSV = f"{FORCE_TOP_MONITOR}.csv"
FORCE_BOTTOM_CSV = f"{FORCE_BOTTOM_MONITOR}.csv"
MONITOR_COLUMNS = ("Time[s]", "X[N]", "Y[N]", "Z[N]", "Total[N]")
#: Relative precision of MUSEN's printed times: half a unit of the 6th significant digit
#: is at most 5e-6 of the value (with some slack).
TIME_PRECISION = 6e-6


@dataclass(frozen=True)
class MonitorForce:
    """One platen's monitor: sample times [s] and the force on the platen [N], (n, 3)."""

    time: np.ndarray
    force: np.ndarray


@dataclass(frozen=True)
class BondActivity:
    """MUSEN's bonds: ids, the spheres' particles.csv ids and the end of activity [s]."""

    bond_id: np.ndarray
    i: np.ndarray
    j: np.ndarray
    t_end: np.ndarray


def read_monitor(path: Path) -> MonitorForce:
    """A ``GeometriesAnalyzer`` force monitor (``;``-separated, one header line)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path} is missing (CMUSEN's force monitor)")
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    header = tuple(c.strip() for c in lines[0].split(";")) if lines else ()
    if header != MONITOR_COLUMNS:
        raise DataError(f"{path}: header must be {'; '.join(MONITOR_COLUMNS)}")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = line.split(";")
        if len(parts) != len(MONITOR_COLUMNS):
            raise DataError(f"{path}: line {number} has {len(parts)} fields, expected {len(MONITOR_COLUMNS)}")
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            raise DataError(f"{path}: line {number} is not numeric") from None
    data = np.array(rows, dtype=float).reshape(-1, len(MONITOR_COLUMNS))
    if len(data) == 0:
        raise DataError(f"{path} holds no sample")
    if not np.all(np.isfinite(data)):
        raise DataError(f"{path}: non-finite number")
    if np.any(np.diff(data[:, 0]) <= 0):
        raise DataError(f"{path}: times must increase")
    return MonitorForce(time=data[:, 0], force=data[:, 1:4])


def read_bondmap(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``bondmap.csv``: MUSEN bond ids and the (m, 2) particles.csv ids of their spheres."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path} is missing (written by `coreshell export-musen`)")
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows or rows[0] != ["bond_id", "i", "j"]:
        raise DataError(f"{path}: header must be bond_id,i,j")
    try:
        values = np.array([[int(v) for v in row] for row in rows[1:]], dtype=np.int64).reshape(-1, 3)
    except ValueError:
        raise DataError(f"{path}: ids must be integers, three a line") from None
    return values[:, 0], values[:, 1:]


def final_bonds_path(folder: Path) -> Path:
    """``final_bonds.txt``, or its gzipped copy."""
    folder = Path(folder)
    for name in (FINAL_BONDS_NAME, f"{FINAL_BONDS_NAME}.gz"):
        if (folder / name).is_file():
            return folder / name
    raise DataError(f"{folder / FINAL_BONDS_NAME} is missing (CMUSEN's text export of the bonds)")


def _bond_fields(tokens: list[str]) -> tuple[int, int, int, float] | None:
    """Bond id, sphere ids and t_end of one exported object line (None: not a bond).

    The constant part of a line is ``0 id 1 type 5 geometry... 24 t_start t_end``; for a
    bond (type 9) the geometry is ``left right diameter initial_length``.
    """
    if len(tokens) < 6 or tokens[0] != "0" or tokens[2] != "1":
        raise ValueError("no '0 id 1 type' at the start")
    if tokens[3] != "9":
        return None
    k = 11 if len(tokens) > 9 and tokens[9] == "23" else 9  # skip a material, if exported
    if tokens[4] != "5" or len(tokens) < k + 3 or tokens[k] != "24":
        raise ValueError("expected '5 left right diameter length [23 material] 24 t_start t_end'")
    return int(tokens[1]), int(tokens[5]), int(tokens[6]), float(tokens[k + 2])


def read_bond_activity(path: Path) -> BondActivity:
    """The bonds of a MUSEN text export (``TEXT_EXPORT_CONST`` with id, type, geometry and
    activity interval, material off)."""
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    rows = []
    try:
        with opener(path, "rt", encoding="utf-8") as fh:
            for number, line in enumerate(fh, start=1):
                tokens = line.split()
                if not tokens:
                    continue
                try:
                    fields = _bond_fields(tokens)
                except ValueError as exc:
                    raise DataError(f"{path}: line {number}: {exc}") from None
                if fields is not None:
                    rows.append(fields)
    except (OSError, EOFError) as exc:
        raise DataError(f"{path} cannot be read: {exc}") from None
    data = np.array([r[:3] for r in rows], dtype=np.int64).reshape(-1, 3)
    return BondActivity(bond_id=data[:, 0], i=data[:, 1], j=data[:, 2],
                        t_end=np.array([r[3] for r in rows], dtype=float))


def check_bonds(agg: Agglomerate, bond_ids: np.ndarray, pairs: np.ndarray, activity: BondActivity,
                folder: Path) -> np.ndarray:
    """The break time t_end [s] of each bond of ``agg`` (bonds.csv order), after checking
    that the bond map names the agglomerate's bonds and the export holds each one once."""
    if len(pairs) != len(agg.bonds) or not np.array_equal(pairs, agg.bonds):
        raise DataError(f"{folder / BONDMAP_NAME} does not match the agglomerate's bonds.csv")
    position = {int(b): k for k, b in enumerate(bond_ids)}
    if len(position) != len(bond_ids):
        raise DataError(f"{folder / BONDMAP_NAME}: a bond id appears twice")
    t_end = np.full(len(bond_ids), np.nan)
    for b, i, j, t in zip(activity.bond_id, activity.i, activity.j, activity.t_end):
        k = position.get(int(b))
        if k is None or (i, j) != tuple(pairs[k]):
            raise DataError(f"{FINAL_BONDS_NAME}: bond {b} ({i}, {j}) is not in {BONDMAP_NAME}")
        t_end[k] = t
    if np.isnan(t_end).any():
        raise DataError(f"{FINAL_BONDS_NAME} lacks {int(np.isnan(t_end).sum())} bonds of {BONDMAP_NAME}")
    return t_end


def sample_steps(time: np.ndarray, timestep: float, path: Path, end_step: int | None = None) -> np.ndarray:
    """Steps of the monitor rows from MUSEN's printed times (6 significant digits).

    MUSEN saves every ``every`` steps (the first sample's step) and once more at its end,
    ``end_step`` (where MUSEN's running sum of the time step reaches END_TIME,
    :func:`~wrapper.run.musen.scene.musen_end_step`). A row
    takes its predecessor's step plus ``every`` where that fits the printed time (the last
    row ``end_step`` first), else the nearest step; so the steps stay exact also where 6
    digits no longer resolve one step (beyond about 0.01 s at 1e-7 s steps). A time that
    fits no step is refused: the outputs were made with another time step.
    """
    time = np.asarray(time, dtype=float)
    tolerance = TIME_PRECISION * np.abs(time) + 1e-3 * timestep
    steps = np.rint(time / timestep).astype(np.int64)
    positive = steps[steps > 0]
    every = int(positive[0]) if len(positive) else 0
    for k in range(1, len(steps)):
        candidates = [steps[k - 1] + every]
        if k == len(steps) - 1 and end_step is not None:
            candidates.insert(0, end_step)
        fitting = [c for c in candidates if abs(time[k] - c * timestep) <= tolerance[k]]
        if fitting:
            steps[k] = fitting[0]
    error = np.abs(time - steps * timestep)
    if np.any(error > tolerance):
        k = int(np.argmax(error - tolerance))
        raise DataError(
            f"{path}: time {time[k]:g} s is no multiple of the time step {timestep:g} s; "
            "were the MUSEN outputs made with other settings?"
        )
    return steps


def break_steps(t_end: np.ndarray, timestep: float) -> np.ndarray:
    """Step of each bond's break (the first step at or after t_end); -1 for intact bonds."""
    broken = t_end < ACTIVITY_END
    steps = np.full(len(t_end), -1, dtype=np.int64)
    steps[broken] = np.ceil(t_end[broken] / timestep).astype(np.int64)
    return steps


def deformation(displacement: float, height: float, platen_gap: float) -> float:
    """Deformation [-] as the deck defines it: travel beyond the two gaps over the height."""
    return (displacement - 2.0 * platen_gap) / height if platen_gap > 0 else displacement / height


def force_raw_text(steps: np.ndarray, deck_meta: dict[str, Any], speed: float, top: np.ndarray,
                   bottom: np.ndarray, bonds_intact: np.ndarray) -> str:
    """``force.txt`` as the deck's ``fix print`` writes it (a title line, then the rows)."""
    timestep, height, gap = deck_meta["timestep"], deck_meta["height"], deck_meta["platen_gap"]
    lines = ["# step time displacement deformation force_top force_bottom bonds_intact"]
    for s, f_top, f_bottom, n in zip(steps, top, bottom, bonds_intact):
        time = float(s) * timestep
        displacement = speed * time
        lines.append(f"{int(s)} {fmt(time)} {fmt(displacement)} {fmt(deformation(displacement, height, gap))} "
                     f"{fmt(f_top)} {fmt(f_bottom)} {int(n)}")
    return "\n".join(lines) + "\n"


def broken_raw_text(steps: np.ndarray, pairs: np.ndarray) -> str:
    """``broken_bonds.txt``: ``step id1 id2`` (LAMMPS atom ids) of each broken bond."""
    lines = [f"{int(s)} {int(i) + 1} {int(j) + 1}" for s, (i, j) in zip(steps, pairs) if s >= 0]
    return "".join(line + "\n" for line in lines)


def load_samples(musen_dir: Path, timestep: float, end_step: int | None = None) -> tuple[np.ndarray, ...]:
    """Steps, MUSEN's times [s] and the compressive load [N] on both platens, with a first
    row at step 0 (no load); ``end_step``: see :func:`sample_steps`."""
    top = read_monitor(musen_dir / FORCE_TOP_CSV)
    bottom = read_monitor(musen_dir / FORCE_BOTTOM_CSV)
    if not np.array_equal(top.time, bottom.time):
        raise DataError(f"{FORCE_TOP_CSV} and {FORCE_BOTTOM_CSV} of {musen_dir} have different times")
    steps = sample_steps(top.time, timestep, musen_dir / FORCE_TOP_CSV, end_step)
    if end_step is not None and steps[-1] != end_step:
        # The only trace of the height (and so of the direction) in MUSEN's outputs.
        raise DataError(
            f"{musen_dir / FORCE_TOP_CSV} ends at step {steps[-1]}, not at step {end_step} where a run "
            "with these settings and direction ends: other settings or direction, or CMUSEN stopped early?"
        )
    # The platens push on the spheres; the spheres push the upper platen up (+z) and the
    # lower one down, so the load is +Z on top and -Z at the bottom.
    time, f_top, f_bottom = top.time, top.force[:, 2], -bottom.force[:, 2]
    if steps[0] > 0:
        steps, time = np.concatenate([[0], steps]), np.concatenate([[0.0], time])
        f_top, f_bottom = np.concatenate([[0.0], f_top]), np.concatenate([[0.0], f_bottom])
    return steps, time, f_top, f_bottom


def intact_counts(t_end: np.ndarray, time: np.ndarray) -> np.ndarray:
    """Bonds active at each sample time: MUSEN's activity interval holds t < t_end.

    Both times are MUSEN's printed values (6 digits, rounded alike), so a bond that broke
    in the sample's own step counts as broken there.
    """
    ends = np.sort(t_end)
    return len(ends) - np.searchsorted(ends, time, side="right")


def musen_raw_files(musen_dir: Path, agg: Agglomerate, deck_meta: dict[str, Any],
                    compression: CompressionSettings) -> dict[str, Any]:
    """The texts of ``force.txt`` and ``broken_bonds.txt`` and a few counts."""
    musen_dir = Path(musen_dir)
    timestep, speed = deck_meta["timestep"], compression.speed
    end_step = musen_end_step(musen_timing(deck_meta, compression).end_time, timestep)
    steps, time, f_top, f_bottom = load_samples(musen_dir, timestep, end_step)
    bond_ids, pairs = read_bondmap(musen_dir / BONDMAP_NAME)
    activity = read_bond_activity(final_bonds_path(musen_dir))
    t_end = check_bonds(agg, bond_ids, pairs, activity, musen_dir)
    broken_at = break_steps(t_end, timestep)
    intact = intact_counts(t_end, time)
    return {
        "force": force_raw_text(steps, deck_meta, speed, f_top, f_bottom, intact),
        "broken": broken_raw_text(broken_at, pairs),
        "n_samples": len(steps),
        # MUSEN's saving interval in steps (the last interval may be shorter)
        "sample_every": int(np.bincount(np.diff(steps)).argmax()) if len(steps) > 1 else 0,
        "n_broken_bonds": int((broken_at >= 0).sum()),
        "last_step": int(steps[-1]),
    }


def write_run_data(stage: Path, agg: Agglomerate, g: CompressionGeometry, settings: SimulationSettings) -> None:
    """The run folder's ``agglomerate.data``: the rotated agglomerate, as a LAMMPS run's."""
    write_text_atomic(Path(stage) / DATA_NAME, agglomerate_data(agg, g.positions, settings.particles.density,
                                                                g.z_bottom, g.z_top))


def write_run_records(stage: Path, raw: dict[str, Any], regions=None) -> None:
    """The raw files of :func:`musen_raw_files` and the CSVs made from them, in ``stage``
    (``regions``: the region of every sphere, for broken_bonds.csv's region columns)."""
    write_text_atomic(Path(stage) / FORCE_RAW, raw["force"])
    write_text_atomic(Path(stage) / BROKEN_RAW, raw["broken"])
    write_csvs(stage, regions)


def run_fields(musen_dir: Path, raw: dict[str, Any], meta: dict[str, Any], compression: CompressionSettings,
               extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """What ``run.json`` records of a MUSEN run read from ``musen_dir``: the keys of a LAMMPS
    run's record that studies read, and the ``musen`` entry (``extra``: how CMUSEN ran)."""
    return {
        "steps_done": raw["last_step"],
        "stopped_early": False,
        "musen": {
            "folder": str(Path(musen_dir).resolve()),
            "timestep": meta["timestep"],
            "steps": musen_steps(meta, compression),
            "steps_done": raw["last_step"],
            "sample_every": raw["sample_every"],
            "n_samples": raw["n_samples"],
            "n_broken_bonds": raw["n_broken_bonds"],
            **(extra or {}),
        },
    }


def import_musen(
    musen_dir: str | Path,
    agglomerate_dir: str | Path,
    out_dir: str | Path,
    settings: SimulationSettings = SimulationSettings(),
    direction: Any = (0.0, 0.0, 1.0),
    *,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Make the run folder ``out_dir`` from CMUSEN's outputs in ``musen_dir``.

    ``settings`` and ``direction`` must be those of the export (they give the time step,
    the height and the rotation). ``extra`` goes into the record's ``musen`` entry (how
    CMUSEN ran). Returns the record written to ``run.json``. Raises
    :class:`~wrapper.errors.DataError` for missing or inconsistent files and
    :class:`~wrapper.errors.ParameterError` for bad settings or output folder, before
    anything is written.
    """
    musen_dir, agglomerate_dir, out_dir = Path(musen_dir), Path(agglomerate_dir), Path(out_dir)
    if not musen_dir.is_dir():
        raise DataError(f"MUSEN folder {musen_dir} " + ("is a file, not a folder" if musen_dir.exists()
                                                        else "does not exist"))
    check_replaceable(out_dir, RUN_FILES)
    d = unit_direction(direction)
    agg = read_agglomerate(agglomerate_dir)
    g = compression_geometry(agg, settings, d)
    meta = g.meta()
    raw = musen_raw_files(musen_dir, agg, meta, settings.compression)  # (its errors before anything is written)
    record = {
        "status": "running",
        "engine": "musen",
        "agglomerate": agglomerate_record(agg, agglomerate_dir),
        "settings": settings.to_dict(),
        "direction": list(d),
        "deck": meta,
        "wall_time": (extra or {}).get("wall_time"),
        "coreshell_version": __version__,
        "model": code_identity(),  # which code made it (wrapper.identity)
        "units": "SI (m, s, N)",
    }

    def read(stage: Path) -> dict[str, Any]:
        write_run_records(stage, raw, region_names(agg))
        return run_fields(musen_dir, raw, meta, settings.compression, extra)

    return build_run_folder(out_dir, record, lambda stage: write_run_data(stage, agg, g, settings), read)
