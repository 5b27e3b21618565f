"""Primary-particle size distributions of a region (SI units, radii in m).

Three kinds, each truncated to ``[r_min, r_max]`` where that applies:

``discrete``   radii ``r_k`` with *volume* fractions ``phi_k`` (what a user sets: the share
               of the particle volume made of each size). The number fractions follow
               exactly, ``p_k = (phi_k / r_k^3) / sum_j (phi_j / r_j^3)``; for two sizes
               this is the paper's ``a = m r2^3 / (m r2^3 + (1 - m) r1^3)``.
``lognormal``  radii whose *number* distribution is lognormal with the given median and
               sigma (of ln r), truncated to ``[r_min, r_max]``.
``uniform``    radii uniform (by number) on ``[r_min, r_max]``.

Every distribution draws radii from uniform numbers by its inverse CDF
(:meth:`SizeDistribution.radii_from_uniform`), so a region's sequence of radii is a
function of the generator's stream alone, and gives the moments the packing needs:
the mean sphere volume (number-weighted) and the volume-weighted fractions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Union

import numpy as np
from scipy import special

from wrapper.errors import ParameterError
import wrapper.microstructure.portable as portable
from wrapper.microstructure.parameters import check_number

__all__ = [
    "DiscreteSizes",
    "LognormalSizes",
    "SizeDistribution",
    "UniformSizes",
    "size_distribution",
]

_FRACTION_TOL = 1e-9


def check_numbers(name: str, values: Any) -> tuple[float, ...]:
    """``values`` as a tuple of finite floats, or :class:`ParameterError`."""
    if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
        raise ParameterError(f"{name} must be a list of numbers, got {values!r}")
    return tuple(check_number(f"{name}[{k}]", v) for k, v in enumerate(values))


def _check_range(kind: str, r_min: float, r_max: float) -> None:
    if r_min <= 0:
        raise ParameterError(f"{kind} r_min must be > 0 m, got {r_min:g}")
    if r_min >= r_max:
        raise ParameterError(f"{kind} r_min ({r_min:g} m) must be smaller than r_max ({r_max:g} m)")


@dataclass(frozen=True)
class DiscreteSizes:
    """A discrete set of radii [m] with volume fractions (summing to 1)."""

    radii: tuple[float, ...]
    volume_fractions: tuple[float, ...]

    kind = "discrete"

    def __post_init__(self) -> None:
        radii = check_numbers("discrete radii", self.radii)
        fractions = check_numbers("discrete volume_fractions", self.volume_fractions)
        object.__setattr__(self, "radii", radii)
        object.__setattr__(self, "volume_fractions", fractions)
        if not radii:
            raise ParameterError("discrete radii must not be empty")
        if len(radii) != len(fractions):
            raise ParameterError(
                f"discrete radii ({len(radii)}) and volume_fractions ({len(fractions)}) differ in length"
            )
        if min(radii) <= 0:
            raise ParameterError(f"discrete radii must be > 0 m, got {min(radii):g}")
        if len(set(radii)) != len(radii):
            raise ParameterError("discrete radii must be different from each other")
        if min(fractions) < 0:
            raise ParameterError(f"discrete volume_fractions must be >= 0, got {min(fractions):g}")
        if abs(sum(fractions) - 1.0) > _FRACTION_TOL:
            raise ParameterError(f"discrete volume_fractions must sum to 1, got {sum(fractions):.12g}")

    @property
    def r_min(self) -> float:
        return min(r for r, f in zip(self.radii, self.volume_fractions) if f > 0)

    @property
    def r_max(self) -> float:
        return max(r for r, f in zip(self.radii, self.volume_fractions) if f > 0)

    def number_fractions(self) -> np.ndarray:
        """``p_k = (phi_k / r_k^3) / sum_j (phi_j / r_j^3)``. Two sizes are written as the
        paper writes them, ``a = m r2^3 / (m r2^3 + (1 - m) r1^3)``, in the same floating-point
        operations, and the second fraction is ``1 - a`` (so the draw ``u < a`` is the
        paper's); more sizes use the radii relative to the largest (no underflow)."""
        if len(self.radii) == 2:
            (r1, r2), (m1, m2) = self.radii, self.volume_fractions
            num = m1 * r2**3
            a = num / (num + m2 * r1**3)
            return np.array([a, 1.0 - a])
        scale = max(self.radii)
        w = np.asarray(self.volume_fractions) / portable.cube(np.asarray(self.radii) / scale)  # CPU-independent
        p = w / w.sum()
        p[-1] = 1.0 - p[:-1].sum()
        return p

    def mean_sphere_volume(self) -> float:
        """Number-weighted mean sphere volume [m^3]."""
        total = 0.0
        for p, r in zip(self.number_fractions(), self.radii):
            total = total + float(p) * r**3
        return 4.0 / 3.0 * math.pi * total

    def volume_fraction_at_least(self, r: float) -> float:
        """Share of the particle volume in spheres of radius >= r [m]: the sum of the
        volume fractions of those radii."""
        return float(sum(f for radius, f in zip(self.radii, self.volume_fractions) if radius >= r))

    def radii_from_uniform(self, u: np.ndarray) -> np.ndarray:
        """Radii [m] by the inverse CDF of the number distribution (size k where
        ``u < p_0 + ... + p_k`` first holds)."""
        p = self.number_fractions()
        edges = np.cumsum(p[:-1])
        index = np.searchsorted(edges, u, side="right")
        return np.asarray(self.radii)[index]

    def quantile(self, q: np.ndarray) -> np.ndarray:
        """The smallest radius whose :meth:`cdf` reaches ``q`` (radii in increasing order,
        unlike the draw, which keeps the order given)."""
        present = np.asarray(self.volume_fractions) > 0  # a radius of fraction 0 is never drawn
        order = np.argsort(np.asarray(self.radii)[present])
        radii = np.asarray(self.radii)[present][order]
        cumulative = np.cumsum(self.number_fractions()[present][order])
        index = np.searchsorted(cumulative, np.asarray(q, dtype=float) - 1e-15, side="left")
        return radii[np.minimum(index, len(radii) - 1)]

    def cdf(self, r: np.ndarray) -> np.ndarray:
        """Number fraction of radii <= r."""
        r = np.asarray(r, dtype=float)
        out = np.zeros_like(r)
        for p, radius in zip(self.number_fractions(), self.radii):
            out = out + p * (r >= radius)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "radii": list(self.radii), "volume_fractions": list(self.volume_fractions)}


@dataclass(frozen=True)
class LognormalSizes:
    """Radii [m] with a lognormal number distribution (median, sigma of ln r), truncated."""

    median: float
    sigma: float
    r_min: float
    r_max: float

    kind = "lognormal"

    def __post_init__(self) -> None:
        for name in ("median", "sigma", "r_min", "r_max"):
            object.__setattr__(self, name, check_number(f"lognormal {name}", getattr(self, name)))
        if self.median <= 0:
            raise ParameterError(f"lognormal median must be > 0 m, got {self.median:g}")
        if self.sigma <= 0:
            raise ParameterError(f"lognormal sigma must be > 0, got {self.sigma:g}")
        _check_range("lognormal", self.r_min, self.r_max)
        if not self.r_min <= self.median <= self.r_max:
            raise ParameterError(
                f"lognormal median ({self.median:g} m) must lie in [r_min, r_max] = "
                f"[{self.r_min:g}, {self.r_max:g}] m"
            )

    def _z(self, r: float) -> float:
        return (math.log(r) - math.log(self.median)) / self.sigma

    def _cdf_bounds(self) -> tuple[float, float]:
        return special.ndtr(self._z(self.r_min)), special.ndtr(self._z(self.r_max))

    def radii_from_uniform(self, u: np.ndarray) -> np.ndarray:
        lo, hi = self._cdf_bounds()
        z = special.ndtri(lo + np.asarray(u, dtype=float) * (hi - lo))
        # portable.exp, not np.exp: the same radii on every CPU.
        return np.clip(self.median * portable.exp(self.sigma * z), self.r_min, self.r_max)

    def quantile(self, q: np.ndarray) -> np.ndarray:
        return self.radii_from_uniform(q)

    def cdf(self, r: np.ndarray) -> np.ndarray:
        """Number fraction of radii <= r."""
        lo, hi = self._cdf_bounds()
        r = np.clip(np.asarray(r, dtype=float), self.r_min, self.r_max)
        z = (portable.log(r) - math.log(self.median)) / self.sigma  # not np.log: CPU-independent
        return (special.ndtr(z) - lo) / (hi - lo)

    def mean_sphere_volume(self) -> float:
        """E[4/3 pi r^3] of the truncated lognormal: ``median^3 exp(9 s^2 / 2)`` times the
        ratio of the normal CDFs shifted by ``3 s`` (exact)."""
        s = self.sigma
        a, b = self._z(self.r_min), self._z(self.r_max)
        mass = special.ndtr(b) - special.ndtr(a)
        shifted = special.ndtr(b - 3 * s) - special.ndtr(a - 3 * s)
        return 4.0 / 3.0 * math.pi * self.median**3 * math.exp(4.5 * s * s) * shifted / mass

    def volume_fraction_at_least(self, r: float) -> float:
        """Share of the particle volume in spheres of radius >= r [m]. The volume-weighted
        density ``r^3 f(r)`` of a lognormal is a lognormal of ln-median ``ln(median) + 3 s^2``,
        so the share is a ratio of normal CDFs shifted by ``3 s`` (exact)."""
        s = self.sigma
        r = min(max(float(r), self.r_min), self.r_max)
        a, b, z = self._z(self.r_min), self._z(self.r_max), self._z(r)
        total = special.ndtr(b - 3 * s) - special.ndtr(a - 3 * s)
        return float((special.ndtr(b - 3 * s) - special.ndtr(z - 3 * s)) / total)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "median": self.median, "sigma": self.sigma,
                "r_min": self.r_min, "r_max": self.r_max}


@dataclass(frozen=True)
class UniformSizes:
    """Radii [m] uniform by number on ``[r_min, r_max]``."""

    r_min: float
    r_max: float

    kind = "uniform"

    def __post_init__(self) -> None:
        for name in ("r_min", "r_max"):
            object.__setattr__(self, name, check_number(f"uniform {name}", getattr(self, name)))
        _check_range("uniform", self.r_min, self.r_max)

    def radii_from_uniform(self, u: np.ndarray) -> np.ndarray:
        return self.r_min + np.asarray(u, dtype=float) * (self.r_max - self.r_min)

    def quantile(self, q: np.ndarray) -> np.ndarray:
        return self.radii_from_uniform(q)

    def cdf(self, r: np.ndarray) -> np.ndarray:
        """Number fraction of radii <= r."""
        r = np.asarray(r, dtype=float)
        return np.clip((r - self.r_min) / (self.r_max - self.r_min), 0.0, 1.0)

    def mean_sphere_volume(self) -> float:
        """E[4/3 pi r^3] = pi (b^4 - a^4) / (3 (b - a))."""
        a, b = self.r_min, self.r_max
        return math.pi * (b**4 - a**4) / (3.0 * (b - a))

    def volume_fraction_at_least(self, r: float) -> float:
        """Share of the particle volume in spheres of radius >= r [m]:
        ``(b^4 - r^4) / (b^4 - a^4)`` for r in [a, b]."""
        a, b = self.r_min, self.r_max
        r = min(max(float(r), a), b)
        return (b**4 - r**4) / (b**4 - a**4)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "r_min": self.r_min, "r_max": self.r_max}


SizeDistribution = Union[DiscreteSizes, LognormalSizes, UniformSizes]

_KINDS = {"discrete": DiscreteSizes, "lognormal": LognormalSizes, "uniform": UniformSizes}
_KEYS = {
    "discrete": {"kind", "radii", "volume_fractions"},
    "lognormal": {"kind", "median", "sigma", "r_min", "r_max"},
    "uniform": {"kind", "r_min", "r_max"},
}


def size_distribution(data: Mapping[str, Any] | SizeDistribution) -> SizeDistribution:
    """A size distribution from a mapping (a TOML table with ``kind``), or the object itself."""
    if isinstance(data, (DiscreteSizes, LognormalSizes, UniformSizes)):
        return data
    if not isinstance(data, Mapping):
        raise ParameterError(f"a size distribution must be a table, got {data!r}")
    kind = data.get("kind")
    if not isinstance(kind, str) or kind not in _KINDS:
        raise ParameterError(f"size distribution kind must be one of {', '.join(_KINDS)}, got {kind!r}")
    unknown = sorted(set(data) - _KEYS[kind])
    missing = sorted(_KEYS[kind] - set(data))
    if unknown:
        raise ParameterError(f"unknown {kind} size distribution key(s): {', '.join(unknown)}")
    if missing:
        raise ParameterError(f"{kind} size distribution needs {', '.join(missing)}")
    return _KINDS[kind](**{k: v for k, v in data.items() if k != "kind"})
