"""Files of an agglomerate folder.

``particles.csv``     ``id,x,y,z,radius,region``: ids from 0, metres, region ``core``/``shell``
``bonds.csv``         ``i,j,radius,length``: ids of particles.csv, metres (length = centre distance)
``summary.json``      measured properties, the seed and all parameters
``agglomerate.dump``  the spheres as a LAMMPS text dump (ids from 1, as in LAMMPS), for OVITO

Floats are written with the shortest text that reads back exactly, so the same seed gives
the same bytes and a folder read back gives the same agglomerate.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from wrapper.errors import CoreShellError, DataError
from wrapper.fileio import fmt, json_text, staged_directory
from wrapper.microstructure.agglomerate import Agglomerate
from wrapper.microstructure.bonds import bond_volume
from wrapper.microstructure.model import MicrostructureModel, region_index, region_name
from wrapper.microstructure.models import model_from_mapping
from wrapper.microstructure.parameters import AgglomerateParameters, NetworkSettings, PackingSettings

PARTICLE_COLUMNS = ("id", "x", "y", "z", "radius", "region")
BOND_COLUMNS = ("i", "j", "radius", "length")
FILES = ("particles.csv", "bonds.csv", "summary.json", "agglomerate.dump")
#: Files that may sit in an agglomerate folder besides FILES (made by `coreshell plot`).
EXTRA_FILES = ("cut.png", "profile.png")


def particles_csv(agg: Agglomerate) -> str:
    lines = [",".join(PARTICLE_COLUMNS)]
    n_regions = len(agg.model.bounds())  # type: ignore[union-attr]
    names = [region_name(k, n_regions) for k in range(n_regions)]
    for k, ((x, y, z), r, g) in enumerate(zip(agg.positions, agg.radii, agg.region)):
        lines.append(f"{k},{fmt(x)},{fmt(y)},{fmt(z)},{fmt(r)},{names[g]}")
    return "\n".join(lines) + "\n"


def bonds_csv(agg: Agglomerate) -> str:
    lines = [",".join(BOND_COLUMNS)]
    for (i, j), rb, length in zip(agg.bonds, agg.bond_radii, agg.bond_lengths):
        lines.append(f"{i},{j},{fmt(rb)},{fmt(length)}")
    return "\n".join(lines) + "\n"


def dump_text(agg: Agglomerate, timestep: int = 0) -> str:
    """A LAMMPS ``dump custom`` frame with ``id type radius x y z region`` (type 1 large:
    the paper's r1, or the largest radius of a general model)."""
    r = agg.radius
    lines = [
        "ITEM: TIMESTEP",
        str(timestep),
        "ITEM: NUMBER OF ATOMS",
        str(agg.n_particles),
        "ITEM: BOX BOUNDS ff ff ff",
        *[f"{fmt(-r)} {fmt(r)}"] * 3,
        "ITEM: ATOMS id type radius x y z region",
    ]
    large = agg.parameters.r_large if agg.parameters is not None else float(agg.radii.max(initial=0.0))
    for k, ((x, y, z), rad, g) in enumerate(zip(agg.positions, agg.radii, agg.region)):
        kind = 1 if rad == large else 2
        lines.append(f"{k + 1} {kind} {fmt(rad)} {fmt(x)} {fmt(y)} {fmt(z)} {int(g)}")
    return "\n".join(lines) + "\n"


def write_agglomerate(agg: Agglomerate, out_dir: str | Path) -> Path:
    """Write the agglomerate's files into ``out_dir`` (atomically: all or nothing new)."""
    out_dir = Path(out_dir)
    with staged_directory(out_dir, set(FILES) | set(EXTRA_FILES)) as stage:
        (stage / "particles.csv").write_text(particles_csv(agg), encoding="utf-8")
        (stage / "bonds.csv").write_text(bonds_csv(agg), encoding="utf-8")
        (stage / "agglomerate.dump").write_text(dump_text(agg), encoding="utf-8")
        (stage / "summary.json").write_text(json_text(agg.summary()), encoding="utf-8")
    return out_dir


def _read_csv(path: Path, columns: tuple[str, ...]) -> list[list[str]]:
    if not path.is_file():
        raise DataError(f"{path} is missing")
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows or tuple(rows[0]) != columns:
        raise DataError(f"{path}: header must be {','.join(columns)}")
    body = rows[1:]
    for n, row in enumerate(body, start=2):
        if len(row) != len(columns):
            raise DataError(f"{path}: line {n} has {len(row)} fields, expected {len(columns)}")
    return body


def _floats(path: Path, rows: list[list[str]], cols: slice) -> np.ndarray:
    try:
        values = np.array([[float(v) for v in row[cols]] for row in rows], dtype=float)
    except ValueError as exc:
        raise DataError(f"{path}: {exc}") from None
    if values.size and not np.all(np.isfinite(values)):
        raise DataError(f"{path}: non-finite number")
    return values


def read_agglomerate(folder: str | Path) -> Agglomerate:
    """Read an agglomerate folder written by :func:`write_agglomerate`.

    Raises :class:`~wrapper.errors.DataError` for a missing folder or file, a bad header,
    a malformed number, ids out of order or bonds that name unknown spheres.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"agglomerate folder {folder} does not exist")
    summary_path = folder / "summary.json"
    if not summary_path.is_file():
        raise DataError(f"{summary_path} is missing")
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
        if "parameters" in summary:
            parameters: AgglomerateParameters | None = AgglomerateParameters.from_mapping(summary["parameters"])
            model = MicrostructureModel.from_parameters(parameters)  # type: ignore[arg-type]
        else:
            parameters, model = None, model_from_mapping(summary["model"])
        packing = PackingSettings.from_mapping(summary.get("packing", {}))
        network = NetworkSettings.from_mapping(summary.get("network", {}))
        core_radius = float(summary.get("core_radius") or model.bounds()[0][1])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, CoreShellError) as exc:
        raise DataError(f"{summary_path} is corrupt: {exc}") from None

    prows = _read_csv(folder / "particles.csv", PARTICLE_COLUMNS)
    ids = [row[0] for row in prows]
    if ids != [str(k) for k in range(len(prows))]:
        raise DataError(f"{folder / 'particles.csv'}: ids must run 0, 1, 2, ... in order")
    pvals = _floats(folder / "particles.csv", prows, slice(1, 5)).reshape(-1, 4)
    try:
        region = np.array([region_index(row[5]) for row in prows], dtype=np.int16)
    except ValueError:
        raise DataError(f"{folder / 'particles.csv'}: region must be core, shell or shell<k>") from None
    if len(region) and region.max() >= len(model.bounds()):
        raise DataError(f"{folder / 'particles.csv'}: region {int(region.max())} beyond the model's "
                        f"{len(model.bounds())} regions")
    if np.any(pvals[:, 3] <= 0):
        raise DataError(f"{folder / 'particles.csv'}: radii must be positive")

    brows = _read_csv(folder / "bonds.csv", BOND_COLUMNS)
    try:
        pairs = np.array([[int(row[0]), int(row[1])] for row in brows], dtype=np.int64)
    except ValueError as exc:
        raise DataError(f"{folder / 'bonds.csv'}: {exc}") from None
    pairs = pairs.reshape(-1, 2)
    if pairs.size and (pairs.min() < 0 or pairs.max() >= len(prows) or np.any(pairs[:, 0] == pairs[:, 1])):
        raise DataError(f"{folder / 'bonds.csv'}: bond ids must name two different particles")
    bvals = _floats(folder / "bonds.csv", brows, slice(2, 4)).reshape(-1, 2)
    if np.any(bvals <= 0):
        raise DataError(f"{folder / 'bonds.csv'}: bond radius and length must be positive")

    radii = pvals[:, 3]
    volumes = bond_volume(bvals[:, 1], radii[pairs[:, 0]], radii[pairs[:, 1]], bvals[:, 0], network.binder_volume)
    threshold = summary.get("threshold")
    return Agglomerate(
        positions=pvals[:, :3].copy(),
        radii=radii.copy(),
        region=region,
        bonds=pairs,
        bond_radii=bvals[:, 0].copy(),
        bond_lengths=bvals[:, 1].copy(),
        bond_volumes=volumes,
        parameters=parameters,
        packing=packing,
        core_radius=core_radius,
        threshold=None if threshold is None or not math.isfinite(threshold) else float(threshold),
        seed=summary.get("seed"),
        network=network,
        properties={k: v for k, v in summary.items()
                    if k not in ("seed", "parameters", "model", "packing", "network", "units")},
        model=model,
    )
