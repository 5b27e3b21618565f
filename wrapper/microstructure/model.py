"""The general microstructure model: a core and any number of concentric shells, each with
its own size distribution and packing density (the paper's outlook, Section 5).

The paper's core-shell agglomerate is the case of two regions with two discrete sizes:
:meth:`MicrostructureModel.from_parameters` writes :class:`AgglomerateParameters` in this
form, and the generator gives the same agglomerate, byte for byte, from either.

A model as a TOML table (``coreshell generate --config FILE``)::

    radius = 4e-3                 # agglomerate radius [m]
    binder = 0.1                  # b
    bond_radius_ratio = 0.4       # r_B

    [[regions]]                   # from the centre outwards
    outer_radius = 2e-3           # [m]; the last region's is the agglomerate radius
    density = 0.56
    sizes = { kind = "discrete", radii = [0.5e-3, 0.25e-3], volume_fractions = [0.7, 0.3] }

    [[regions]]
    density = 0.5
    sizes = { kind = "lognormal", median = 0.25e-3, sigma = 0.3, r_min = 0.1e-3, r_max = 0.6e-3 }

One region's outer radius (not the last) may be left out when the model gives its overall
mixing, ``mixing = { radius_at_least = 0.5e-3, volume_fraction = 0.5 }``: the share of the
whole particle volume in spheres of radius >= ``radius_at_least``. The missing radius is
then what gives that share, formula (1) of the paper generalised to any distributions and
densities (:func:`solve_outer_radius`); with all radii given, ``mixing`` is checked.

Lengths in m. Validated once, here: radii and fractions (``distributions``), outer radii
increasing and inside the agglomerate, densities in (0, MAX_PACKING_DENSITY], every
sphere smaller than the agglomerate and the innermost region able to hold its largest
sphere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from wrapper.errors import ParameterError
import wrapper.microstructure.portable as portable
from wrapper.microstructure.distributions import DiscreteSizes, SizeDistribution, size_distribution
from wrapper.microstructure.initial import ball_volume, draw_radii, uniform_in_shell
from wrapper.microstructure.parameters import (
    MAX_PACKING_DENSITY,
    AgglomerateParameters,
    check_number,
    reject_unknown_keys,
)

__all__ = ["MicrostructureModel", "Region", "mixture_median", "region_index",
           "region_name", "shell_overlap", "solve_outer_radius"]


def region_name(k: int, n_regions: int) -> str:
    """``core``, then ``shell`` (one shell) or ``shell1``, ``shell2``, ... (several)."""
    if k == 0:
        return "core"
    return "shell" if n_regions == 2 else f"shell{k}"


def region_index(name: str) -> int:
    """The inverse of :func:`region_name` (ValueError for anything else)."""
    if name == "core":
        return 0
    if name == "shell":
        return 1
    if name.startswith("shell") and name[5:].isdigit() and int(name[5:]) >= 1:
        return int(name[5:])
    raise ValueError(name)


def check_scalars(model: Any) -> None:
    """Validate (and store as floats) a model's radius [m], binder b and r_B."""
    for name in ("radius", "binder", "bond_radius_ratio"):
        object.__setattr__(model, name, check_number(name, getattr(model, name)))
    if model.radius <= 0:
        raise ParameterError(f"radius must be > 0 m, got {model.radius:g}")
    if model.binder < 0:
        raise ParameterError(f"binder must be >= 0, got {model.binder:g}")
    if not 0.0 < model.bond_radius_ratio <= 1.0:
        raise ParameterError(f"bond_radius_ratio must lie in (0, 1], got {model.bond_radius_ratio:g}")


def shell_overlap(a0: float, a1: float, b0: float, b1: float) -> float:
    """Volume [m^3] of the intersection of the spherical shells [a0, a1] and [b0, b1]."""
    lo, hi = max(a0, b0), min(a1, b1)
    return 4.0 / 3.0 * math.pi * (hi**3 - lo**3) if hi > lo else 0.0


def mixture_median(weights: Sequence[float], sizes: Sequence[Any]) -> float:
    """Median radius [m] of the mixture of number distributions ``sizes`` with ``weights``
    (bisection on the mixture's CDF to machine precision); NaN without weight."""
    total = float(sum(weights))
    if total <= 0:
        return float("nan")
    lo = min(s.r_min for s, w in zip(sizes, weights) if w > 0)
    hi = max(s.r_max for s, w in zip(sizes, weights) if w > 0)

    def cdf(r: float) -> float:
        return sum(w * float(s.cdf(np.array(r))) for s, w in zip(sizes, weights)) / total

    if cdf(lo) >= 0.5:
        return lo
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cdf(mid) < 0.5 else (lo, mid)
    return hi


_MODEL_KEYS = {"radius", "binder", "bond_radius_ratio", "regions", "mixing"}
_MIXING_KEYS = {"radius_at_least", "volume_fraction"}
_MIXING_TOL = 1e-9


def check_mixing(mixing: Any) -> tuple[float, float]:
    """(radius_at_least [m] > 0, volume fraction in [0, 1]) as floats."""
    try:
        at_least, fraction = mixing
    except (TypeError, ValueError):
        raise ParameterError("mixing must be (radius_at_least [m], volume_fraction)") from None
    at_least = check_number("mixing radius_at_least", at_least)
    fraction = check_number("mixing volume_fraction", fraction)
    if at_least <= 0:
        raise ParameterError(f"mixing radius_at_least must be > 0 m, got {at_least:g}")
    if not 0.0 <= fraction <= 1.0:
        raise ParameterError(f"mixing volume_fraction must lie in [0, 1], got {fraction:g}")
    return at_least, fraction


def solve_outer_radius(radius: float, outer: Sequence[float | None], densities: Sequence[float],
                       sizes: Sequence[SizeDistribution], radius_at_least: float,
                       volume_fraction: float) -> float:
    """The one missing outer radius [m] (``None`` in ``outer``, not the last region) that
    makes the share of the particle volume in spheres of radius >= ``radius_at_least`` equal
    ``volume_fraction`` (m).

    With ``phi_k`` the share of region k's particle volume in those spheres, ``eta_k`` its
    density and ``V_k`` its volume, the condition ``sum_k eta_k V_k (phi_k - m) = 0`` is
    linear in the cube ``u`` of the missing radius, which sits in ``V_j`` (``+u``) and
    ``V_{j+1}`` (``-u``). For a core and a shell of equal density it is the paper's formula
    (1), ``u / R^3 = (m - m_S) / (m_C - m_S)``. Raises :class:`ParameterError` when the
    two regions it separates have the same ``eta (phi - m)`` (any radius fits, or none) or
    when the solution does not lie between its neighbours.
    """
    missing = [k for k, x in enumerate(outer) if x is None]
    if len(missing) != 1:
        raise ParameterError(f"mixing computes one outer radius; {len(missing)} are missing")
    j = missing[0]
    if j == len(outer) - 1:
        raise ParameterError("the last region's outer radius is the agglomerate radius; leave out another")
    phi = [s.volume_fraction_at_least(radius_at_least) for s in sizes]

    def particle_volumes(u: float) -> list[float]:
        """eta_k V_k / (4 pi / 3) with the missing radius cubed = u."""
        cubes = [u if k == j else (radius if k == len(outer) - 1 else float(x)) ** 3  # type: ignore[arg-type]
                 for k, x in enumerate(outer)]
        return [eta * (c - (cubes[k - 1] if k else 0.0)) for k, (eta, c) in enumerate(zip(densities, cubes))]

    def excess(u: float) -> float:
        return sum(v * (f - volume_fraction) for v, f in zip(particle_volumes(u), phi))

    def fraction(u: float) -> float:
        v = particle_volumes(u)
        return sum(x * f for x, f in zip(v, phi)) / sum(v)

    lo = 0.0 if j == 0 else float(outer[j - 1]) ** 3  # type: ignore[arg-type]
    hi = (radius if j + 1 == len(outer) - 1 else float(outer[j + 1])) ** 3  # type: ignore[arg-type]
    e_lo, e_hi = excess(lo), excess(hi)
    if math.isclose(e_lo, e_hi, rel_tol=1e-12, abs_tol=1e-15 * radius**3):
        raise ParameterError(
            f"regions {j} and {j + 1} hold the same share of spheres >= {radius_at_least:g} m "
            f"at the same density: mixing {volume_fraction:g} gives no outer radius for region {j}; "
            "give it explicitly"
        )
    u = lo + e_lo * (hi - lo) / (e_lo - e_hi)  # the excess is linear in u
    if not lo < u < hi:
        f_lo, f_hi = sorted((fraction(lo), fraction(hi)))
        raise ParameterError(
            f"no outer radius of region {j} gives mixing {volume_fraction:g} (volume fraction of "
            f"spheres >= {radius_at_least:g} m): with these regions it lies between {f_lo:.6g} "
            f"and {f_hi:.6g}"
        )
    return u ** (1.0 / 3.0)


_REGION_KEYS = {"outer_radius", "density", "sizes"}


@dataclass(frozen=True)
class Region:
    """One region: spheres whose initial centres lie between the previous region's outer
    radius and ``outer_radius`` [m], drawn from ``sizes`` up to ``density`` times the
    region's volume."""

    outer_radius: float
    density: float
    sizes: SizeDistribution

    def __post_init__(self) -> None:
        object.__setattr__(self, "outer_radius", check_number("outer_radius", self.outer_radius))
        object.__setattr__(self, "density", check_number("density", self.density))
        object.__setattr__(self, "sizes", size_distribution(self.sizes))

    def to_dict(self) -> dict[str, Any]:
        return {"outer_radius": self.outer_radius, "density": self.density, "sizes": self.sizes.to_dict()}


@dataclass(frozen=True)
class MicrostructureModel:
    """Agglomerate radius [m], regions from the centre outwards, binder b and r_B."""

    radius: float
    regions: tuple[Region, ...]
    binder: float = 0.1
    bond_radius_ratio: float = 0.4
    #: (radius_at_least [m], volume fraction): the overall share of the particle volume in
    #: spheres of at least that radius, checked against the regions (None: not given).
    mixing: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        check_scalars(self)
        object.__setattr__(self, "regions", tuple(self.regions))
        if not self.regions:
            raise ParameterError("a model needs at least one region")
        if len(self.regions) > 1000:
            raise ParameterError(f"at most 1000 regions, got {len(self.regions)}")
        inner = 0.0
        for k, region in enumerate(self.regions):
            where = f"region {k}"
            if region.outer_radius <= inner:
                raise ParameterError(
                    f"{where}: outer_radius {region.outer_radius:g} m must exceed the previous "
                    f"region's {inner:g} m (a shell cannot lie inside its core)"
                )
            if not 0.0 < region.density <= MAX_PACKING_DENSITY:
                raise ParameterError(
                    f"{where}: density must lie in (0, {MAX_PACKING_DENSITY}] (random close packing), "
                    f"got {region.density:g}"
                )
            if region.sizes.r_max >= self.radius:
                raise ParameterError(
                    f"{where}: spheres of radius {region.sizes.r_max:g} m do not fit the agglomerate "
                    f"radius {self.radius:g} m"
                )
            inner = region.outer_radius
        if not math.isclose(self.regions[-1].outer_radius, self.radius, rel_tol=1e-12):
            raise ParameterError(
                f"the last region's outer_radius {self.regions[-1].outer_radius:g} m must be the "
                f"agglomerate radius {self.radius:g} m"
            )
        first = self.regions[0]
        if first.outer_radius < first.sizes.r_max:
            raise ParameterError(
                f"region 0: outer radius {first.outer_radius:g} m is smaller than the radius "
                f"{first.sizes.r_max:g} m of the spheres it must hold"
            )
        if self.mixing is not None:
            self._check_mixing()

    def _check_mixing(self) -> None:
        at_least, fraction = check_mixing(self.mixing)
        object.__setattr__(self, "mixing", (at_least, fraction))
        have = self.volume_fraction_at_least(at_least)
        if abs(have - fraction) > _MIXING_TOL:
            raise ParameterError(
                f"mixing {fraction:g} contradicts the regions, which hold {have:.9g} of the particle "
                f"volume in spheres >= {at_least:g} m; leave out one region's outer_radius to compute it"
            )

    def volume_fraction_at_least(self, r: float) -> float:
        """Target share of the whole particle volume in spheres of radius >= r [m]."""
        particle = [reg.density * (ball_volume(hi) - ball_volume(lo))
                    for (lo, hi), reg in zip(self.bounds(), self.regions)]
        return sum(v * reg.sizes.volume_fraction_at_least(r) for v, reg in zip(particle, self.regions)) / sum(particle)

    def bounds(self) -> list[tuple[float, float]]:
        """(inner, outer) radius [m] of every region."""
        out, inner = [], 0.0
        for region in self.regions:
            out.append((inner, region.outer_radius))
            inner = region.outer_radius
        return out

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"radius": self.radius, "binder": self.binder,
                               "bond_radius_ratio": self.bond_radius_ratio,
                               "regions": [r.to_dict() for r in self.regions]}
        if self.mixing is not None:
            out["mixing"] = {"radius_at_least": self.mixing[0], "volume_fraction": self.mixing[1]}
        return out

    def initial_configuration(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(radii [m], centres [m], region index) of the initial configuration (steps 1 and
        3): region by region, its radii drawn up to its density, its centres uniform in its
        shell, in this order from the generator's stream."""
        radii, positions, labels = [], [], []
        for k, ((inner, outer), reg) in enumerate(zip(self.bounds(), self.regions)):
            new = draw_radii(rng, ball_volume(outer) - ball_volume(inner), reg.density, reg.sizes)
            radii.append(new)
            positions.append(uniform_in_shell(rng, len(new), inner, outer))
            labels.append(np.full(len(new), k, np.int16))
        return np.concatenate(radii), np.concatenate(positions), np.concatenate(labels)

    # ------------------------------------------------------------ targets (profiles.py)
    def region_sizes(self, k: int) -> SizeDistribution:
        """The size distribution of region k."""
        return self.regions[k].sizes

    def _overlaps(self, edges: np.ndarray) -> np.ndarray:
        """(bins, regions): volume [m^3] of each shell between edges in each region."""
        return np.array([[shell_overlap(edges[b], edges[b + 1], lo, hi) for lo, hi in self.bounds()]
                         for b in range(len(edges) - 1)])

    def target_density(self, edges: np.ndarray) -> np.ndarray:
        """Target packing density in each shell between ``edges`` [m]: the regions'
        densities weighted by their volume in the shell."""
        densities = np.array([r.density for r in self.regions])
        return (self._overlaps(edges) * densities).sum(axis=1) / np.diff(4.0 / 3.0 * math.pi * portable.cube(edges))

    def target_median(self, edges: np.ndarray) -> np.ndarray:
        """Target median radius [m] per shell: the regions' number distributions mixed by
        their expected numbers of centres in the shell."""
        sizes = [r.sizes for r in self.regions]
        weights = self._overlaps(edges) * np.array([r.density / r.sizes.mean_sphere_volume() for r in self.regions])
        return np.array([mixture_median(list(w), sizes) for w in weights])

    def size_classes(self) -> list[float] | None:
        """The radii of the discrete distributions, largest first; None if a region's is continuous."""
        if not all(isinstance(r.sizes, DiscreteSizes) for r in self.regions):
            return None
        return sorted({x for r in self.regions for x in r.sizes.radii}, reverse=True)  # type: ignore[union-attr]

    def target_volume_fractions(self, edges: np.ndarray) -> dict[float, np.ndarray]:
        """Per radius, its target share of the particle volume in each shell."""
        particle = self._overlaps(edges) * np.array([r.density for r in self.regions])
        out = {}
        for x in self.size_classes() or []:
            phi = np.array([dict(zip(r.sizes.radii, r.sizes.volume_fractions)).get(x, 0.0)  # type: ignore[union-attr]
                            for r in self.regions])
            out[x] = (particle * phi).sum(axis=1) / particle.sum(axis=1)
        return out

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> "MicrostructureModel":
        """Build from a mapping (a TOML document, see the module docstring)."""
        if not isinstance(data, Mapping):
            raise ParameterError("a model must be a table")
        reject_unknown_keys("model", data, _MODEL_KEYS)
        if "radius" not in data:
            raise ParameterError("a model needs radius (the agglomerate radius [m])")
        radius = check_number("radius", data["radius"])
        regions_data = data.get("regions")
        if not isinstance(regions_data, list) or not regions_data:
            raise ParameterError("a model needs [[regions]] (at least one, from the centre outwards)")
        mixing = None
        if "mixing" in data:
            spec = data["mixing"]
            if not isinstance(spec, Mapping):
                raise ParameterError("mixing must be a table { radius_at_least = ..., volume_fraction = ... }")
            reject_unknown_keys("mixing", spec, _MIXING_KEYS)
            for key in sorted(_MIXING_KEYS):
                if key not in spec:
                    raise ParameterError(f"mixing needs {key}")
            mixing = check_mixing((spec["radius_at_least"], spec["volume_fraction"]))
        outer: list[float | None] = []
        densities, sizes = [], []
        for k, item in enumerate(regions_data):
            if not isinstance(item, Mapping):
                raise ParameterError(f"region {k} must be a table")
            reject_unknown_keys(f"region {k}", item, _REGION_KEYS)
            for key in ("density", "sizes"):
                if key not in item:
                    raise ParameterError(f"region {k} needs {key}")
            last = k == len(regions_data) - 1
            if "outer_radius" not in item and not last and mixing is None:
                raise ParameterError(f"region {k} needs outer_radius (only the last region may omit it, "
                                     "or one more when the model gives mixing)")
            # The last region ends at the agglomerate radius (a different one given is refused
            # by the model); any other may be left out only for the mixing to compute it.
            given = item.get("outer_radius", radius if last else None)
            outer.append(None if given is None else check_number(f"region {k} outer_radius", given))
            densities.append(check_number(f"region {k} density", item["density"]))
            sizes.append(size_distribution(item["sizes"]))
        if None in outer:
            assert mixing is not None
            j = outer.index(None)
            outer[j] = solve_outer_radius(radius, outer, densities, sizes, *mixing)
        regions = tuple(Region(x, eta, s) for x, eta, s in zip(outer, densities, sizes))
        extra = {k: data[k] for k in ("binder", "bond_radius_ratio") if k in data}
        return cls(radius=radius, regions=regions, mixing=mixing, **extra)

    @classmethod
    def from_parameters(cls, p: AgglomerateParameters) -> "MicrostructureModel":
        """The paper's core-shell agglomerate: a core of radius r_C (formula (1)) and a
        shell, both of the sizes (r1, r2) with volume fractions (m_C, 1 - m_C) and
        (m_S, 1 - m_S), at the same density."""
        assert p.shell_mixing is not None
        rc = p.resolved_core_radius()
        sizes = [DiscreteSizes((p.r_large, p.r_small), (m, 1.0 - m)) for m in (p.core_mixing, p.shell_mixing)]
        return cls(
            radius=p.radius,
            regions=(Region(rc, p.density, sizes[0]), Region(p.radius, p.density, sizes[1])),
            binder=p.binder,
            bond_radius_ratio=p.bond_radius_ratio,
        )
