"""Read an agglomerate folder (particles.csv, bonds.csv) with NumPy alone."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Agglomerate:
    positions: np.ndarray  # (n, 3) [m]
    radii: np.ndarray  # (n,) [m]
    bonds: np.ndarray  # (m, 2) sphere ids
    bond_radii: np.ndarray  # (m,) [m]
    bond_lengths: np.ndarray  # (m,) [m]


def read_agglomerate(folder: str | Path) -> Agglomerate:
    folder = Path(folder)
    p = np.genfromtxt(folder / "particles.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    p = np.atleast_1d(p)
    b = np.atleast_1d(np.genfromtxt(folder / "bonds.csv", delimiter=",", names=True, dtype=float, encoding="utf-8"))
    order = np.argsort(p["id"])
    p = p[order]
    positions = np.stack([p["x"], p["y"], p["z"]], axis=1).astype(float)
    if b.size:
        bonds = np.stack([b["i"], b["j"]], axis=1).astype(np.int64)
        return Agglomerate(positions, p["radius"].astype(float), bonds, b["radius"].astype(float),
                           b["length"].astype(float))
    empty = np.empty(0)
    return Agglomerate(positions, p["radius"].astype(float), np.empty((0, 2), dtype=np.int64), empty, empty)


def rotation_to_z(direction) -> np.ndarray:
    """A rotation matrix taking the unit vector ``direction`` to +z (Rodrigues)."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    if np.array_equal(d, z):
        return np.eye(3)
    c = float(d @ z)
    if c <= -1.0 + 1e-15:
        return np.diag([1.0, -1.0, -1.0])
    k = np.cross(d, z)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + kx + kx @ kx / (1.0 + c)
