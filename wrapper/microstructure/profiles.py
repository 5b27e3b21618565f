"""Measured radial profiles and size distributions of an agglomerate, beside the model's
targets (``summary.json``: ``radial_profile``, ``size_distribution``). SI units.

Radial profiles use ``PROFILE_BINS`` shells of equal volume, edges ``R (k / N)^(1/3)``.
Per shell:

* ``packing_density``: the volume of the spheres inside the shell over its volume, each
  sphere split exactly between the shells it cuts (:func:`sphere_in_ball`);
  ``packing_density_target``: the regions' densities weighted by their volume in the shell;
* ``volume_fraction`` (when every region has a discrete distribution): per radius, its
  share of the particle volume in the shell, and the target from the regions' volume
  fractions weighted by their particle volume in the shell;
* ``median_radius``: the median radius of the spheres whose centres lie in the shell, and
  the target median of the regions' number distributions mixed by their expected
  numbers of centres in the shell;
* ``bonds_per_sphere``: mean number of bonds of the spheres whose centres lie in it.

Per region (by the region a sphere was generated in): the number of spheres and, for a
discrete distribution, the measured volume fractions beside the target; for a continuous
one, the 10/50/90 % number quantiles beside the target's and the Kolmogorov-Smirnov
distance between the measured radii and the target distribution.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

import wrapper.microstructure.portable as portable
from wrapper.microstructure.distributions import DiscreteSizes
from wrapper.microstructure.model import region_name

if TYPE_CHECKING:
    from wrapper.microstructure.models import Model

PROFILE_BINS = 10
QUANTILES = (0.1, 0.5, 0.9)


def sphere_in_ball(d: np.ndarray, r: np.ndarray, R: float) -> np.ndarray:
    """Volume [m^3] of spheres (centre distance ``d`` from the origin, radius ``r``) inside
    the ball of radius ``R`` centred at the origin (the lens of two spheres)."""
    d = np.asarray(d, dtype=float)
    r = np.asarray(r, dtype=float)
    full = 4.0 / 3.0 * math.pi * portable.cube(r)  # not r**3: CPU-independent (portable.py)
    out = np.where(d + r <= R, full, 0.0)
    ball = (d + R <= r)
    out = np.where(ball, 4.0 / 3.0 * math.pi * R**3, out)
    lens = (d + r > R) & (d < R + r) & ~ball & (d > 0)
    dl, rl = d[lens], r[lens]
    lens_volume = (math.pi * (R + rl - dl) ** 2
                   * (dl**2 + 2 * dl * rl - 3 * rl**2 + 2 * dl * R + 6 * rl * R - 3 * R**2) / (12 * dl))
    # (round-off for almost concentric spheres: never more than either ball)
    out[lens] = np.clip(lens_volume, 0.0, np.minimum(full[lens], 4.0 / 3.0 * math.pi * R**3))
    return out


def radial_profile(positions: np.ndarray, radii: np.ndarray, pairs: np.ndarray,
                   model: "Model", bins: int = PROFILE_BINS) -> dict[str, Any]:
    R = model.radius
    # portable.power/cube, not ** on arrays: the same summary on every CPU (portable.py).
    edges = R * portable.power(np.arange(bins + 1) / bins, 1.0 / 3.0)
    d = np.linalg.norm(positions, axis=1)
    inside = np.stack([sphere_in_ball(d, radii, e) for e in edges[1:]])
    inside = np.vstack([np.zeros(len(radii)), inside])
    per_bin = np.diff(inside, axis=0)  # (bins, n): volume of each sphere in each shell
    shell_volume = np.diff(4.0 / 3.0 * math.pi * portable.cube(edges))
    which = np.clip(np.searchsorted(edges, d, side="right") - 1, 0, bins - 1)
    degree = np.bincount(pairs.ravel(), minlength=len(radii)) if len(pairs) else np.zeros(len(radii))
    medians, bonds = [], []
    for b in range(bins):
        here = which == b
        medians.append(float(np.median(radii[here])) if here.any() else None)
        bonds.append(float(degree[here].mean()) if here.any() else None)
    out: dict[str, Any] = {
        "bins": bins,
        "edges": edges.tolist(),
        "packing_density": (per_bin.sum(axis=1) / shell_volume).tolist(),
        "packing_density_target": np.asarray(model.target_density(edges)).tolist(),
        "median_radius": medians,
        "median_radius_target": np.asarray(model.target_median(edges)).tolist(),
        "bonds_per_sphere": bonds,
    }
    classes = model.size_classes()
    if classes is not None:
        targets = model.target_volume_fractions(edges)
        out["volume_fraction"] = [
            {"radius": r,
             "measured": (per_bin[:, radii == r].sum(axis=1) / np.maximum(per_bin.sum(axis=1), 1e-300)).tolist(),
             "target": np.asarray(targets[r]).tolist()}
            for r in classes
        ]
    return out


def size_distributions(radii: np.ndarray, region: np.ndarray, model: "Model") -> list[dict]:
    out = []
    n_regions = len(model.bounds())
    for k in range(n_regions):
        sizes = model.region_sizes(k)
        mine = np.sort(radii[region == k])
        row: dict[str, Any] = {"region": region_name(k, n_regions), "kind": sizes.kind,
                               "n_particles": len(mine)}
        if isinstance(sizes, DiscreteSizes):
            volume = portable.cube(mine)
            total = float(volume.sum())
            row["radii"] = list(sizes.radii)
            row["volume_fractions"] = [float(volume[mine == r].sum()) / total if total else None
                                       for r in sizes.radii]
            row["volume_fractions_target"] = list(sizes.volume_fractions)
        elif len(mine):
            row["quantiles"] = list(QUANTILES)
            row["radius_quantiles"] = np.quantile(mine, QUANTILES).tolist()
            row["radius_quantiles_target"] = sizes.quantile(np.array(QUANTILES)).tolist()
            cdf = sizes.cdf(mine)
            n = len(mine)
            row["ks_distance"] = float(max(np.max(np.arange(1, n + 1) / n - cdf), np.max(cdf - np.arange(n) / n)))
        out.append(row)
    return out


def profiles(positions: np.ndarray, radii: np.ndarray, region: np.ndarray, pairs: np.ndarray,
             model: "Model") -> dict[str, Any]:
    """``radial_profile`` and ``size_distribution`` of summary.json (see the module docstring)."""
    return {"radial_profile": radial_profile(positions, radii, pairs, model),
            "size_distribution": size_distributions(radii, region, model)}
