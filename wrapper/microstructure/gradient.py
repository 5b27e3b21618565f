"""Continuous radial gradients: the packing density and the size distribution as
functions of the distance from the centre (the paper's outlook, Section 5). SI units.

A gradient model as a TOML table (``coreshell generate --config FILE``)::

    radius = 4e-3
    [gradient]
    stages = 4                        # packing stages of equal thickness, inside out
                                      # (or their inner boundaries [m], e.g. [2.52e-3])
    radii = [0.5e-3, 0.25e-3]         # discrete size classes ...
    volume_fractions = { at = [0.0, 4e-3], values = [[1.0, 0.0], [0.0, 1.0]] }
    density = { at = [0.0, 4e-3], values = [0.56, 0.56] }

or a lognormal whose median follows a profile::

    [gradient]
    sizes = { kind = "lognormal", sigma = 0.3, r_min = 0.1e-3, r_max = 0.6e-3 }
    median = { at = [0.0, 4e-3], values = [0.4e-3, 0.2e-3] }
    density = 0.56

A profile is a constant, piecewise linear through points (``at`` strictly increasing in
[0, radius], constant beyond the end points), or a smooth step between an ``inside`` and
an ``outside`` value: ``{ step = r_s, width = w, inside = ..., outside = ... }`` with the
cubic ``3 t^2 - 2 t^3``, ``t = (rho - r_s + w/2) / w`` clipped to [0, 1] (width 0: a sharp
step, the core-shell model).

Sampling follows the profiles exactly in expectation, by thinning: centres are proposed
uniformly in the ball and kept with probability ``lambda(rho) / lambda_max``, where
``lambda = eta(rho) / v(rho)`` is the number density that gives the particle volume
density ``eta(rho)`` with the local mean sphere volume ``v(rho)``; each kept centre gets a
radius from the local distribution (inverse CDF). Spheres are added until the next would
push the particle volume above the integral of ``eta`` over the ball. The spheres are then
packed stage by stage from the inside out (``stages`` shells of equal thickness, or
the shells between the given boundaries; the spheres proposed in stage k join the
packing at stage k), as the paper packs core and shell: a sharp step with its boundary
as the one stage boundary is the paper's core-shell procedure with the sampling of this
module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from wrapper.errors import ParameterError
import wrapper.microstructure.portable as portable
from wrapper.microstructure.distributions import DiscreteSizes, LognormalSizes, check_numbers, size_distribution
from wrapper.microstructure.model import check_scalars, mixture_median
from wrapper.microstructure.parameters import MAX_PACKING_DENSITY, check_integer, check_number, reject_unknown_keys

__all__ = ["GradientModel", "RadialFunction"]

#: Gauss-Legendre points per shell for the targets (integrals of smooth profiles).
_QUADRATURE = 48


@dataclass(frozen=True)
class RadialFunction:
    """A scalar or vector function of the radial position rho [m] (see the module docstring)."""

    at: tuple[float, ...] = ()
    values: tuple[tuple[float, ...], ...] = ()
    step: float | None = None
    width: float = 0.0
    scalar: bool = True

    @classmethod
    def parse(cls, name: str, data: Any, radius: float, size: int | None) -> "RadialFunction":
        """From a TOML value: a number (or list for vectors), a table of points, or a step."""
        def vector(label: str, v: Any) -> tuple[float, ...]:
            if size is None:
                return (check_number(label, v),)
            if isinstance(v, (str, bytes)) or not isinstance(v, (list, tuple)) or len(v) != size:
                raise ParameterError(f"{label} must be a list of {size} numbers, got {v!r}")
            return tuple(check_number(f"{label}[{k}]", x) for k, x in enumerate(v))

        scalar = size is None
        if not isinstance(data, Mapping):
            return cls(at=(0.0,), values=(vector(name, data),), scalar=scalar)
        if "step" in data:
            reject_unknown_keys(f"{name} step", data, {"step", "width", "inside", "outside"})
            for key in ("inside", "outside"):
                if key not in data:
                    raise ParameterError(f"{name} step needs {key}")
            at = check_number(f"{name} step", data["step"])
            width = check_number(f"{name} width", data.get("width", 0.0))
            if not 0.0 < at < radius:
                raise ParameterError(f"{name} step {at:g} m must lie inside the agglomerate (0, {radius:g})")
            if width < 0:
                raise ParameterError(f"{name} width must be >= 0 m, got {width:g}")
            return cls(at=(at,), values=(vector(f"{name} inside", data["inside"]),
                                         vector(f"{name} outside", data["outside"])), step=at, width=width,
                       scalar=scalar)
        reject_unknown_keys(name, data, {"at", "values"})
        at_raw, values_raw = data.get("at"), data.get("values")
        if not isinstance(at_raw, list) or not isinstance(values_raw, list) or not at_raw:
            raise ParameterError(f"{name} needs lists at [m] and values of the same length")
        if len(at_raw) != len(values_raw):
            raise ParameterError(f"{name}: at ({len(at_raw)}) and values ({len(values_raw)}) differ in length")
        at = tuple(check_number(f"{name} at[{k}]", x) for k, x in enumerate(at_raw))
        if any(b <= a for a, b in zip(at, at[1:])):
            raise ParameterError(f"{name}: at must increase strictly with the radius, got {list(at)}")
        if at[0] < 0 or at[-1] > radius * (1 + 1e-12):
            raise ParameterError(f"{name}: at must lie in [0, {radius:g}] m, got {list(at)}")
        return cls(at=at, values=tuple(vector(f"{name} values[{k}]", v) for k, v in enumerate(values_raw)),
                   scalar=scalar)

    def __call__(self, rho: np.ndarray) -> np.ndarray:
        """Values at rho [m]: shape (len(rho), size)."""
        rho = np.asarray(rho, dtype=float)
        vals = np.asarray(self.values, dtype=float)
        if self.step is not None:
            if self.width > 0:
                t = np.clip((rho - self.step + 0.5 * self.width) / self.width, 0.0, 1.0)
                s = t * t * (3.0 - 2.0 * t)
            else:
                s = (rho >= self.step).astype(float)
            return vals[0][None, :] * (1.0 - s[:, None]) + vals[1][None, :] * s[:, None]
        if len(self.at) == 1:
            return np.broadcast_to(vals[0], (len(rho), vals.shape[1])).copy()
        return np.stack([np.interp(rho, self.at, vals[:, k]) for k in range(vals.shape[1])], axis=1)

    def to_dict(self) -> Any:
        """The TOML form that :meth:`parse` reads back."""
        def value(v: tuple[float, ...]) -> Any:
            return v[0] if self.scalar else list(v)

        if self.step is not None:
            return {"step": self.step, "width": self.width, "inside": value(self.values[0]),
                    "outside": value(self.values[1])}
        if len(self.at) == 1:
            return value(self.values[0])
        return {"at": list(self.at), "values": [value(v) for v in self.values]}


_KEYS = {"stages", "radii", "volume_fractions", "sizes", "median", "density"}
#: More stages than this are a mistake (and would not fit the region labels' range).
MAX_STAGES = 1000


@dataclass(frozen=True)
class GradientModel:
    """Radius [m], a density profile and either discrete size classes with a profile of
    their volume fractions or a lognormal with a profile of its median; ``stages``
    packing stages. See the module docstring."""

    radius: float
    density: RadialFunction
    stages: int | tuple[float, ...] = 4
    radii: tuple[float, ...] | None = None
    volume_fractions: RadialFunction | None = None
    sizes: LognormalSizes | None = None
    median: RadialFunction | None = None
    binder: float = 0.1
    bond_radius_ratio: float = 0.4

    def __post_init__(self) -> None:
        check_scalars(self)
        if isinstance(self.stages, (list, tuple)):
            cuts = tuple(check_number(f"stages[{k}]", c) for k, c in enumerate(self.stages))
            if any(b <= a for a, b in zip(cuts, cuts[1:])) or (cuts and not (0 < cuts[0] and cuts[-1] < self.radius)):
                raise ParameterError(f"stage boundaries must increase strictly inside (0, {self.radius:g}) m, "
                                     f"got {list(cuts)}")
            object.__setattr__(self, "stages", cuts)
        else:
            object.__setattr__(self, "stages", check_integer("stages", self.stages, 1))
        if self.stages_count > MAX_STAGES:
            raise ParameterError(f"at most {MAX_STAGES} stages, got {self.stages_count}")
        grid = self.grid(2001)  # holds every knot and step end: exact for these profiles
        eta = self.density(grid)[:, 0]
        if np.any(eta <= 0) or np.any(eta > MAX_PACKING_DENSITY):
            raise ParameterError(
                f"gradient density must lie in (0, {MAX_PACKING_DENSITY}] (random close packing) at every "
                f"radius, got {eta.min():g} ... {eta.max():g}"
            )
        if (self.radii is None) == (self.sizes is None):
            raise ParameterError("a gradient needs either radii with volume_fractions or sizes with median")
        if self.radii is not None:
            if self.volume_fractions is None:
                raise ParameterError("gradient radii need volume_fractions")
            phi = self.volume_fractions(grid)
            if np.any(phi < -1e-12) or np.any(np.abs(phi.sum(axis=1) - 1.0) > 1e-9):
                raise ParameterError("gradient volume_fractions must be >= 0 and sum to 1 at every radius")
            DiscreteSizes(self.radii, tuple(phi[0]))  # validates the radii
        else:
            if self.median is None:
                raise ParameterError("a gradient lognormal needs a median profile")
            med = self.median(grid)[:, 0]
            assert self.sizes is not None
            if med.min() < self.sizes.r_min or med.max() > self.sizes.r_max:
                raise ParameterError(
                    f"gradient median must stay in [r_min, r_max] = [{self.sizes.r_min:g}, {self.sizes.r_max:g}] m"
                )
        if self.r_max >= self.radius:
            raise ParameterError(f"spheres of radius {self.r_max:g} m do not fit the agglomerate radius {self.radius:g} m")
        thinnest = min(b - a for a, b in self.bounds())
        if thinnest < self.r_max:
            raise ParameterError(
                f"a stage is thinner ({thinnest:g} m) than the largest sphere ({self.r_max:g} m): use fewer stages"
            )

    # ------------------------------------------------------------------ model
    @property
    def stages_count(self) -> int:
        return len(self.stages) + 1 if isinstance(self.stages, tuple) else int(self.stages)

    def grid(self, n: int) -> np.ndarray:
        """``n`` even points in [0, radius] plus every knot of the profiles and the ends of
        every step, each piece between them split in 8 more: the extremes of piecewise-linear
        profiles lie on knots, those of smooth steps at their ends, so a check or a bound on
        this grid sees them."""
        points = set(np.linspace(0.0, self.radius, n).tolist()) | self._knots()
        points |= {f.step for f in self._profiles() if f.step is not None}
        base = np.array(sorted(p for p in points if 0.0 <= p <= self.radius))
        fine = [np.linspace(a, b, 9)[:-1] for a, b in zip(base[:-1], base[1:])]
        return np.concatenate([*fine, base[-1:]])

    @property
    def r_max(self) -> float:
        return max(self.radii) if self.radii is not None else self.sizes.r_max  # type: ignore[union-attr]

    def bounds(self) -> list[tuple[float, float]]:
        if isinstance(self.stages, tuple):
            edges = np.array([0.0, *self.stages, self.radius])
        else:
            edges = self.radius * np.arange(self.stages + 1) / self.stages
            edges[-1] = self.radius
        return [(float(a), float(b)) for a, b in zip(edges[:-1], edges[1:])]

    def local_sizes(self, rho: float) -> DiscreteSizes | LognormalSizes:
        """The size distribution at rho [m]."""
        if self.radii is not None:
            phi = np.clip(self.volume_fractions(np.array([rho]))[0], 0.0, None)  # type: ignore[misc]
            return DiscreteSizes(self.radii, tuple(phi / phi.sum()))
        s = self.sizes
        assert s is not None
        return LognormalSizes(float(self.median(np.array([rho]))[0, 0]), s.sigma, s.r_min, s.r_max)  # type: ignore[misc]

    def _number_fractions(self, rho: np.ndarray) -> np.ndarray:
        """(len(rho), classes): number fractions of the discrete classes at rho."""
        phi = np.clip(self.volume_fractions(rho), 0.0, None)  # type: ignore[misc]
        w = phi / portable.cube(np.asarray(self.radii))  # not **3: CPU-independent (portable.py)
        return w / w.sum(axis=1, keepdims=True)

    def mean_sphere_volume(self, rho: np.ndarray) -> np.ndarray:
        """Local number-weighted mean sphere volume [m^3]."""
        if self.radii is not None:
            return 4.0 / 3.0 * math.pi * (self._number_fractions(rho) * portable.cube(np.asarray(self.radii))).sum(axis=1)
        s = self.sizes
        assert s is not None
        med = self.median(rho)[:, 0]  # type: ignore[misc]
        return np.array([LognormalSizes(float(m), s.sigma, s.r_min, s.r_max).mean_sphere_volume() for m in med])

    def number_density(self, rho: np.ndarray) -> np.ndarray:
        """lambda(rho) = eta(rho) / v(rho) [1/m^3]."""
        return self.density(rho)[:, 0] / self.mean_sphere_volume(rho)

    def particle_volume(self) -> float:
        """Target particle volume [m^3]: the integral of eta over the ball."""
        return self._integral(0.0, self.radius, self._eta)

    def _eta(self, rho: np.ndarray) -> np.ndarray:
        return self.density(rho)[:, 0]

    def _profiles(self) -> list[RadialFunction]:
        return [f for f in (self.density, self.volume_fractions, self.median) if f is not None]

    def _knots(self) -> set[float]:
        """Where the profiles are not smooth: every knot, and the two ends of every step."""
        points: set[float] = set()
        for f in self._profiles():
            points |= {f.step - 0.5 * f.width, f.step + 0.5 * f.width} if f.step is not None else set(f.at)
        return points

    def _integral(self, a: float, b: float, f) -> float:
        """Integral of f(rho) 4 pi rho^2 over [a, b] [m^3 times f]: Gauss-Legendre on each
        smooth piece between the profiles' knots."""
        points = sorted(c for c in self._knots() | {a, b} if a <= c <= b)
        x, w = np.polynomial.legendre.leggauss(_QUADRATURE)
        total = 0.0
        for p, q in zip(points, points[1:]):
            if q > p:
                rho = 0.5 * (q - p) * x + 0.5 * (q + p)
                total += float(np.sum(0.5 * (q - p) * w * f(rho) * 4.0 * math.pi * rho**2))
        return total

    # ------------------------------------------------------------- sampling
    def initial_configuration(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(radii [m], centres [m], stage index) of the initial configuration, by thinning
        (module docstring); sorted by stage, in draw order within a stage."""
        grid = self.grid(4001)
        lam_max = 1.02 * float(self.number_density(grid).max())
        budget = self.particle_volume()
        batch = max(64, int(2.0 * budget / float(self.mean_sphere_volume(grid).min())) + 64)
        radii_chunks, pos_chunks = [], []
        total = 0.0
        while True:
            # portable.power/cube/exp/log (here and in _radii_at), not numpy's: numpy's kernels
            # round by the CPU's SIMD extensions, these give the same spheres on every CPU.
            rho = self.radius * portable.power(rng.random(batch), 1.0 / 3.0)
            lam = self.number_density(rho)
            if np.any(lam > lam_max):  # the thinning would no longer be exact: never silently
                raise RuntimeError(f"thinning bound {lam_max:g} below the number density {lam.max():g}")
            keep = rng.random(batch) * lam_max < lam
            direction = rng.standard_normal((batch, 3))
            direction /= np.linalg.norm(direction, axis=1)[:, None]
            u = rng.random(batch)
            rho, direction, u = rho[keep], direction[keep], u[keep]
            radii = self._radii_at(rho, u)
            cumulative = total + np.cumsum(4.0 / 3.0 * math.pi * portable.cube(radii))
            over = np.flatnonzero(cumulative > budget)
            stop = over[0] if len(over) else len(radii)
            radii_chunks.append(radii[:stop])
            pos_chunks.append(direction[:stop] * rho[:stop, None])
            if len(over):
                break
            total = float(cumulative[-1]) if len(cumulative) else total
        radii = np.concatenate(radii_chunks)
        positions = np.concatenate(pos_chunks)
        edges = np.array([b for _, b in self.bounds()])
        stage = np.minimum(np.searchsorted(edges, np.linalg.norm(positions, axis=1), side="right"),
                           len(edges) - 1)
        order = np.argsort(stage, kind="stable")
        return radii[order], positions[order], stage[order].astype(np.int16)

    def _radii_at(self, rho: np.ndarray, u: np.ndarray) -> np.ndarray:
        if self.radii is not None:
            p = self._number_fractions(rho)
            index = (u[:, None] >= np.cumsum(p, axis=1)[:, :-1]).sum(axis=1)
            return np.asarray(self.radii)[index]
        s = self.sizes
        assert s is not None
        med = self.median(rho)[:, 0]  # type: ignore[misc]
        from scipy import special

        log_med = portable.log(med)
        z_lo = (math.log(s.r_min) - log_med) / s.sigma
        z_hi = (math.log(s.r_max) - log_med) / s.sigma
        lo, hi = special.ndtr(z_lo), special.ndtr(z_hi)
        z = special.ndtri(lo + u * (hi - lo))
        return np.clip(med * portable.exp(s.sigma * z), s.r_min, s.r_max)

    # ------------------------------------------------------------- targets
    def target_density(self, edges: np.ndarray) -> np.ndarray:
        return np.array([self._integral(a, b, self._eta) / (4.0 / 3.0 * math.pi * (b**3 - a**3))
                         for a, b in zip(edges[:-1], edges[1:])])

    def size_classes(self) -> list[float] | None:
        return None if self.radii is None else sorted(self.radii, reverse=True)

    def target_volume_fractions(self, edges: np.ndarray) -> dict[float, np.ndarray]:
        out: dict[float, list[float]] = {r: [] for r in self.size_classes() or []}
        for a, b in zip(edges[:-1], edges[1:]):
            total = self._integral(a, b, self._eta)
            for k, r in enumerate(self.radii or ()):
                part = self._integral(a, b, lambda x, k=k: self._eta(x) * self.volume_fractions(x)[:, k])  # type: ignore[misc]
                out[r].append(part / total)
        return {r: np.array(v) for r, v in out.items()}

    def target_median(self, edges: np.ndarray) -> np.ndarray:
        """Median radius of the centres expected in each shell (their local distributions
        mixed by the expected number of centres, on 24 sub-shells)."""
        out = []
        for a, b in zip(edges[:-1], edges[1:]):
            mids = np.linspace(a, b, 25)
            rho = 0.5 * (mids[:-1] + mids[1:])
            weights = self.number_density(rho) * (portable.cube(mids[1:]) - portable.cube(mids[:-1]))
            out.append(mixture_median(list(weights), [self.local_sizes(float(r)) for r in rho]))
        return np.array(out)

    def region_sizes(self, k: int) -> DiscreteSizes | LognormalSizes:
        """The target distribution of stage k that summary.json compares its measured radii
        with: for discrete sizes the stage's volume fractions (averaged over it, weighted
        by the particle volume); for a lognormal the distribution at the stage's middle."""
        a, b = self.bounds()[k]
        if self.radii is not None:
            phi = self.target_volume_fractions(np.array([a, b]))
            fractions = np.array([float(phi[r][0]) for r in self.radii])
            fractions[-1] = 1.0 - fractions[:-1].sum()
            return DiscreteSizes(self.radii, tuple(np.clip(fractions, 0.0, 1.0)))
        return self.local_sizes(0.5 * (a + b))

    # ------------------------------------------------------------------ I/O
    def to_dict(self) -> dict[str, Any]:
        stages = list(self.stages) if isinstance(self.stages, tuple) else self.stages
        g: dict[str, Any] = {"stages": stages, "density": self.density.to_dict()}
        if self.radii is not None:
            g["radii"] = list(self.radii)
            g["volume_fractions"] = self.volume_fractions.to_dict()  # type: ignore[union-attr]
        else:
            sizes = self.sizes.to_dict()  # type: ignore[union-attr]
            sizes.pop("median")
            g["sizes"] = sizes
            g["median"] = self.median.to_dict()  # type: ignore[union-attr]
        return {"radius": self.radius, "binder": self.binder, "bond_radius_ratio": self.bond_radius_ratio,
                "gradient": g}

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> "GradientModel":
        reject_unknown_keys("model", data, {"radius", "binder", "bond_radius_ratio", "gradient"})
        if "radius" not in data:
            raise ParameterError("a model needs radius (the agglomerate radius [m])")
        radius = check_number("radius", data["radius"])
        if radius <= 0:
            raise ParameterError(f"radius must be > 0 m, got {radius:g}")
        g = data["gradient"]
        if not isinstance(g, Mapping):
            raise ParameterError("[gradient] must be a table")
        reject_unknown_keys("[gradient]", g, _KEYS)
        if "density" not in g:
            raise ParameterError("[gradient] needs density (a number or a profile)")
        kwargs: dict[str, Any] = {
            "radius": radius,
            "density": RadialFunction.parse("gradient density", g["density"], radius, None),
            "stages": (g["stages"] if isinstance(g.get("stages"), list)
                       else check_integer("gradient stages", g.get("stages", 4), 1)),
        }
        if "radii" in g:
            if "sizes" in g or "median" in g:
                raise ParameterError("[gradient] takes radii with volume_fractions, or sizes with median, not both")
            radii = check_numbers("gradient radii", g["radii"])  # sizes and distinctness: the model
            if not radii:
                raise ParameterError("gradient radii must not be empty")
            if "volume_fractions" not in g:
                raise ParameterError("[gradient] radii need volume_fractions (a profile)")
            kwargs["radii"] = radii
            kwargs["volume_fractions"] = RadialFunction.parse("gradient volume_fractions", g["volume_fractions"],
                                                              radius, len(radii))
        elif "sizes" in g:
            sizes = g["sizes"]
            if not isinstance(sizes, Mapping) or sizes.get("kind") != "lognormal":
                raise ParameterError("[gradient] sizes must be a lognormal table (its median from the median profile)")
            if "median" in sizes:
                raise ParameterError("[gradient] sizes takes no median: the median profile gives it")
            for key in ("r_min", "r_max"):
                check_number(f"[gradient] sizes {key}", sizes.get(key))
            if "median" not in g:
                raise ParameterError("[gradient] sizes need a median profile")
            median = RadialFunction.parse("gradient median", g["median"], radius, None)
            m0 = float(median(np.array([0.0]))[0, 0])
            base = size_distribution({**sizes, "median": min(max(m0, sizes.get("r_min", m0)), sizes.get("r_max", m0))})
            kwargs["sizes"] = base
            kwargs["median"] = median
        else:
            raise ParameterError("[gradient] needs radii with volume_fractions, or sizes with median")
        for key in ("binder", "bond_radius_ratio"):
            if key in data:
                kwargs[key] = check_number(key, data[key])
        return cls(**kwargs)
