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
from scipy.spatial import cKDTree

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
#: The deepest overlap of two spheres an agglomerate folder may hold, as a fraction of the
#: smaller radius (centre distance >= r_i + r_j - DEEP_OVERLAP min(r_i, r_j)). The
#: generator's packings have no overlap at all (|x_i - x_j| >= r_i + r_j); two spheres
#: this deep in each other are a copy or a typo, and LAMMPS would give zero or NaN forces.
DEEP_OVERLAP = 0.5
#: How far a sphere's centre may lie from the agglomerate's centre (the origin): this many
#: agglomerate radii plus the largest sphere radius. The generator's spheres all lie within
#: the radius (|x| + r <= R); one far beyond it is no part of the agglomerate, and would
#: blow up LAMMPS's simulation box.
FAR_OUTSIDE = 1.5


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


def _check_placement(path: Path, positions: np.ndarray, radii: np.ndarray, radius: float) -> None:
    """Refuse a sphere far outside the agglomerate (:data:`FAR_OUTSIDE`) and two spheres
    that coincide or overlap by more than :data:`DEEP_OVERLAP` of the smaller radius."""
    r_max = float(radii.max())
    # Scaled by the largest coordinate first, so that no square overflows.
    scale = float(np.max(np.abs(positions)))
    distance = np.linalg.norm(positions / scale, axis=1) * scale if scale > 0 else np.zeros(len(radii))
    limit = FAR_OUTSIDE * radius + r_max
    far = int(np.argmax(distance))
    if distance[far] > limit:
        raise DataError(f"{path}: sphere {far} lies {distance[far]:.4g} m from the agglomerate's centre, beyond "
                        f"{FAR_OUTSIDE:g} x its radius ({radius:.4g} m) plus the largest sphere radius "
                        f"({r_max:.4g} m): no part of the agglomerate")
    if len(radii) < 2:
        return
    tree = cKDTree(positions)

    def refuse(i: np.ndarray, j: np.ndarray, d: np.ndarray) -> None:
        small = np.minimum(radii[i], radii[j])
        overlap = radii[i] + radii[j] - d
        deep = np.flatnonzero(overlap > DEEP_OVERLAP * small)
        if not len(deep):
            return
        k = deep[np.lexsort((np.maximum(i, j)[deep], np.minimum(i, j)[deep], -(overlap / small)[deep]))[0]]
        a, b = sorted((int(i[k]), int(j[k])))
        if d[k] == 0.0:
            raise DataError(f"{path}: spheres {a} and {b} sit at the same position")
        raise DataError(f"{path}: spheres {a} and {b} overlap by {overlap[k]:.4g} m, more than "
                        f"{DEEP_OVERLAP:g} x the smaller radius ({small[k]:.4g} m); a packing's spheres "
                        f"may touch, not sit this deep in each other")

    # Each sphere's nearest neighbour first: cheap, and it finds a pile of coincident
    # spheres before the pair search below would list all their pairs.
    d1, j1 = tree.query(positions, k=2)
    own = np.arange(len(radii))
    other = np.where(j1[:, 0] == own, j1[:, 1], j1[:, 0])  # (coincident points come in either order)
    refuse(own, other, np.linalg.norm(positions - positions[other], axis=1))
    pairs = tree.query_pairs(2.0 * r_max, output_type="ndarray")
    if len(pairs):
        refuse(pairs[:, 0], pairs[:, 1], np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1))


def _check_unique_bonds(path: Path, pairs: np.ndarray) -> None:
    """Refuse a bond listed twice (i-j twice, or i-j and j-i)."""
    if len(pairs) < 2:
        return
    key = np.sort(pairs, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    same = np.flatnonzero(np.all(key[order[1:]] == key[order[:-1]], axis=1))
    if len(same):
        first, second = sorted((int(order[same[0]]), int(order[same[0] + 1])))
        a, b = key[first]
        raise DataError(f"{path}: the bond {a}-{b} is listed twice (lines {first + 2} and {second + 2})")


def read_agglomerate(folder: str | Path) -> Agglomerate:
    """Read an agglomerate folder written by :func:`write_agglomerate`.

    Raises :class:`~wrapper.errors.DataError` for a missing folder or file, a bad header,
    a malformed number, ids out of order, no spheres, coincident or deeply overlapping
    spheres (:data:`DEEP_OVERLAP`), a sphere far outside the agglomerate's radius
    (:data:`FAR_OUTSIDE`), bonds that name unknown spheres or a bond listed twice.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"agglomerate folder {folder} " + ("is a file, not a folder" if folder.exists()
                                                           else "does not exist"))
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
    if not prows:
        raise DataError(f"{folder / 'particles.csv'} holds no spheres (only its header)")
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
    _check_placement(folder / "particles.csv", pvals[:, :3], pvals[:, 3], model.radius)

    brows = _read_csv(folder / "bonds.csv", BOND_COLUMNS)
    try:
        pairs = np.array([[int(row[0]), int(row[1])] for row in brows], dtype=np.int64)
    except ValueError as exc:
        raise DataError(f"{folder / 'bonds.csv'}: {exc}") from None
    pairs = pairs.reshape(-1, 2)
    if pairs.size and (pairs.min() < 0 or pairs.max() >= len(prows) or np.any(pairs[:, 0] == pairs[:, 1])):
        raise DataError(f"{folder / 'bonds.csv'}: bond ids must name two different particles")
    _check_unique_bonds(folder / "bonds.csv", pairs)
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
