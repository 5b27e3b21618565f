"""Compression directions spread almost evenly over the half sphere z >= 0.

Uniaxial compression along d and along -d is the same experiment, so directions are
taken on the upper half sphere only. The points form a Fibonacci (golden-angle) lattice on
the half sphere: ``z_k = 1 - (k + 1/2)/n`` (equal-area bands, since the area of a spherical
zone is proportional to its height) and azimuth ``phi_k = k * pi (3 - sqrt 5)``. This is
deterministic and close to the best spread known for any n.
"""

from __future__ import annotations

import math

import numpy as np

from wrapper.errors import ParameterError
from wrapper.microstructure.parameters import check_integer

GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors on the half sphere z >= 0, deterministic and almost even."""
    n = check_integer("number of directions", n, 1)
    k = np.arange(n, dtype=float)
    z = 1.0 - (k + 0.5) / n
    rho = np.sqrt(1.0 - z * z)
    phi = k * GOLDEN_ANGLE
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def spread_order(points: np.ndarray) -> np.ndarray:
    """Indices of ``points`` in farthest-point order for axial directions (d ~ -d).

    Starts at index 0 and adds, each time, the point whose smallest axial angle
    arccos|d . e| to the points taken so far is the largest (ties: the lowest index).
    Every prefix of the order is a well spread subset, and the subset of k points is
    contained in the subset of k + 1: a study scaled down to k of its n directions runs
    exactly the runs the full study runs, and more directions later only add runs.
    """
    points = check_unit_vectors(points)
    n = len(points)
    order = [0]
    gap = np.full(n, np.inf)
    for _ in range(n - 1):
        last = points[order[-1]]
        gap = np.minimum(gap, np.arccos(np.clip(np.abs(points @ last), 0.0, 1.0)))
        gap[order[-1]] = -1.0
        gap[order] = -1.0
        order.append(int(np.argmax(gap)))
    return np.array(order, dtype=int)


def angular_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest angle [rad] between unit vectors (broadcasting), in [0, pi]."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    return np.arctan2(cross, dot)  # accurate at small and large angles alike


def reflect(points: np.ndarray, marks: np.ndarray | None = None):
    """Add the reflection -S_i of every point, with the same mark (the paper's symmetry)."""
    points = np.asarray(points, dtype=float)
    both = np.concatenate([points, -points])
    if marks is None:
        return both
    marks = np.asarray(marks, dtype=float)
    return both, np.concatenate([marks, marks])


def check_unit_vectors(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ParameterError("directions must be an (n, 3) array")
    if not np.allclose(np.linalg.norm(points, axis=1), 1.0, atol=1e-9):
        raise ParameterError("directions must be unit vectors")
    return points
