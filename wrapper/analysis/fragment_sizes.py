"""Fragments of a run and their size distribution, for compression and impact runs alike.

At a moment of the run (its end, or a compression's breakage) the fragments are the
connected components of the bonds still intact then (``wrapper.analysis.fragments``). For
each: its spheres, volume [m^3], mass [kg] and volume-equivalent diameter
``(6 V / pi)^(1/3)`` [m]. The fragment size distribution is the cumulative volume share
``Q3(d)`` of the fragments up to each diameter (comminution's usual measure). Debris are
fragments of fewer than 4 spheres (the paper's threshold); the damage ratio is broken
bonds over all bonds; the breakage decision is the paper's criterion
(:func:`~wrapper.analysis.fragments.fragment_state`). SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wrapper.analysis.fragments import MIN_FRAGMENT_PARTICLES, fragment_labels, fragment_state


@dataclass(frozen=True)
class FragmentReport:
    """The fragments at one moment, largest first (SI units)."""

    moment: str  # "end" or "breakage"
    time: float  # s
    labels: np.ndarray  # fragment index of each sphere (0 = the largest)
    n_spheres: np.ndarray  # per fragment
    volume: np.ndarray  # m^3 per fragment
    mass: np.ndarray  # kg per fragment
    n_bonds: int
    n_broken: int
    broken: bool  # the paper's criterion
    n_fragments: int  # fragments of at least 4 spheres

    @property
    def diameter(self) -> np.ndarray:
        """Volume-equivalent diameter [m] of each fragment."""
        return (6.0 * self.volume / math.pi) ** (1.0 / 3.0)

    @property
    def largest_share(self) -> float:
        return float(self.volume[0] / self.volume.sum())

    @property
    def debris_share(self) -> float:
        """Volume share of the fragments of fewer than 4 spheres."""
        return float(self.volume[self.n_spheres < MIN_FRAGMENT_PARTICLES].sum() / self.volume.sum())

    @property
    def damage_ratio(self) -> float:
        """Broken bonds over all bonds (0 without bonds)."""
        return self.n_broken / self.n_bonds if self.n_bonds else 0.0

    def distribution(self) -> tuple[np.ndarray, np.ndarray]:
        """(diameters ascending [m], cumulative volume share Q3 up to each [-])."""
        order = np.argsort(self.diameter, kind="stable")
        return self.diameter[order], np.cumsum(self.volume[order]) / self.volume.sum()

    def to_dict(self) -> dict[str, Any]:
        d, q3 = self.distribution()
        return {
            "moment": self.moment,
            "time": self.time,
            "broken": self.broken,
            "n_fragments": self.n_fragments,
            "n_components": int(len(self.volume)),
            "largest_share": self.largest_share,
            "debris_share": self.debris_share,
            "damage_ratio": self.damage_ratio,
            "n_bonds": self.n_bonds,
            "n_broken_bonds": self.n_broken,
            "fragments": [{"spheres": int(n), "volume": float(v), "mass": float(m), "diameter": float(dd)}
                          for n, v, m, dd in zip(self.n_spheres, self.volume, self.mass, self.diameter)],
            "size_distribution": {"diameter": d.tolist(), "q3": q3.tolist()},
            "units": "SI: time s, volume m^3, mass kg, diameter m (volume-equivalent), shares of the volume",
        }


def fragment_report(moment: str, time: float, bonds: np.ndarray, intact: np.ndarray, radii: np.ndarray,
                    density: float) -> FragmentReport:
    """The fragments of spheres ``radii`` [m] (density [kg/m^3]) held by the bonds
    ``bonds[intact]`` ((m, 2) sphere indices, a boolean mask of the intact ones)."""
    radii = np.asarray(radii, dtype=float)
    bonds = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
    intact = np.asarray(intact, dtype=bool)
    raw = fragment_labels(len(radii), bonds[intact])
    volumes = 4.0 / 3.0 * math.pi * radii**3
    state = fragment_state(raw, volumes)
    volume = np.bincount(raw, weights=volumes)
    count = np.bincount(raw)
    # Largest first (by volume, then by the lowest sphere index for a stable order).
    first = np.unique(raw, return_index=True)[1]  # each component's lowest sphere index
    order = np.lexsort((first, -volume))
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    return FragmentReport(moment=moment, time=float(time), labels=rank[raw], n_spheres=count[order],
                          volume=volume[order], mass=density * volume[order], n_bonds=len(bonds),
                          n_broken=int((~intact).sum()), broken=state.broken, n_fragments=state.n_fragments)


def fragment_velocity(report: FragmentReport, index: int, masses: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """Mass-weighted mean velocity [m/s] of fragment ``index`` (its centre of mass's)."""
    keep = report.labels == index
    m = np.asarray(masses, dtype=float)[keep]
    return (m[:, None] * np.asarray(velocities, dtype=float)[keep]).sum(axis=0) / m.sum()
