"""Parameters of the core-shell microstructure model, validated once at the edge.

All lengths are in metres. The defaults are the paper's Table 2 (core mixing ratio 0.7,
the sample agglomerate of its Figure 3).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

from wrapper.errors import ParameterError

#: Highest packing density accepted. Random close packing of a 2:1 binary mixture lies
#: near 0.66; the force-biased algorithm cannot go beyond it, so a higher target is
#: rejected before any work is done.
MAX_PACKING_DENSITY = 0.66

_REL_TOL = 1e-12


def check_number(name: str, value: Any) -> float:
    """Return ``value`` as a finite float, or raise :class:`ParameterError`.

    Booleans and strings are rejected even though Python could convert them: a string
    where a number belongs is a user error, never silently accepted.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return value


def check_integer(name: str, value: Any, minimum: int | None = None) -> int:
    """Return ``value`` as an int (no bool, no float), or raise :class:`ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise ParameterError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def reject_unknown_keys(kind: str, data: Mapping[str, Any], known: set[str]) -> None:
    unknown = sorted(set(data) - known)
    if unknown:
        raise ParameterError(
            f"unknown {kind} key(s): {', '.join(unknown)} (known: {', '.join(sorted(known))})"
        )


def number_fraction(mixing_ratio: float, r_large: float, r_small: float) -> float:
    """Number fraction of large spheres for a volumetric mixing ratio (paper, Section 2.1).

    ``a = m r2^3 / (m r2^3 + (1 - m) r1^3)``, where ``m`` is the volume fraction of large
    spheres in the particle volume, ``r1`` the large and ``r2`` the small radius.
    """
    num = mixing_ratio * r_small**3
    den = num + (1.0 - mixing_ratio) * r_large**3
    return num / den


def core_radius_formula(radius: float, mixing: float, core_mixing: float, shell_mixing: float) -> float:
    """Core radius from the paper's formula (1): ``r_C = r ((m - m_S)/(m_C - m_S))^(1/3)``.

    Raises :class:`ParameterError` when ``m_C = m_S`` (any core radius fits, or none) or when
    the ratio lies outside (0, 1), where no core radius gives the wanted mixing ratios.
    """
    if math.isclose(core_mixing, shell_mixing, rel_tol=0.0, abs_tol=_REL_TOL):
        raise ParameterError(
            "core_mixing equals shell_mixing: formula (1) gives no core radius; "
            "give core_radius explicitly (allowed only when both equal mixing)"
        )
    ratio = (mixing - shell_mixing) / (core_mixing - shell_mixing)
    if not 0.0 < ratio < 1.0:
        raise ParameterError(
            f"no core radius gives mixing={mixing:g} with core_mixing={core_mixing:g} and "
            f"shell_mixing={shell_mixing:g}: (m - m_S)/(m_C - m_S) = {ratio:g} is outside (0, 1)"
        )
    return radius * ratio ** (1.0 / 3.0)


@dataclass(frozen=True)
class AgglomerateParameters:
    """The microstructure model's parameters (SI units, lengths in m).

    Attributes
    ----------
    radius : agglomerate radius r [m].
    mixing : overall volumetric mixing ratio m (volume fraction of large spheres) [-].
    core_mixing : mixing ratio in the core m_C [-].
    shell_mixing : mixing ratio in the shell m_S [-]; ``None`` means ``1 - core_mixing``.
    r_large : radius r1 of the large spheres [m].
    r_small : radius r2 of the small spheres [m], ``r_small < r_large``.
    density : packing density eta, particle volume / agglomerate volume [-].
    binder : relative binder volume b, binder volume / particle volume [-].
    bond_radius_ratio : r_B, bond radius / radius of the smaller bonded sphere [-].
    core_radius : r_C [m]; ``None`` computes it from formula (1). Must be given when
        ``core_mixing == shell_mixing`` (then both must equal ``mixing``).
    """

    radius: float = 4e-3
    mixing: float = 0.5
    core_mixing: float = 0.7
    shell_mixing: float | None = None
    r_large: float = 0.5e-3
    r_small: float = 0.25e-3
    density: float = 0.56
    binder: float = 0.1
    bond_radius_ratio: float = 0.4
    core_radius: float | None = None

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None and f.name in ("shell_mixing", "core_radius"):
                continue
            object.__setattr__(self, f.name, check_number(f.name, value))
        if self.shell_mixing is None:
            object.__setattr__(self, "shell_mixing", 1.0 - self.core_mixing)
        self._check_ranges()
        # Resolve and check the core radius now, so a bad combination fails at the edge.
        self.resolved_core_radius()

    def _check_ranges(self) -> None:
        if self.radius <= 0:
            raise ParameterError(f"radius must be > 0 m, got {self.radius:g}")
        if self.r_small <= 0:
            raise ParameterError(f"r_small must be > 0 m, got {self.r_small:g}")
        if self.r_large <= 0:
            raise ParameterError(f"r_large must be > 0 m, got {self.r_large:g}")
        if self.r_small >= self.r_large:
            raise ParameterError(
                f"r_small ({self.r_small:g} m) must be smaller than r_large ({self.r_large:g} m)"
            )
        if self.r_large >= self.radius:
            raise ParameterError(
                f"r_large ({self.r_large:g} m) must be smaller than radius ({self.radius:g} m)"
            )
        for name in ("mixing", "core_mixing", "shell_mixing"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ParameterError(f"{name} must lie in [0, 1], got {value:g}")
        if not 0.0 < self.density <= MAX_PACKING_DENSITY:
            raise ParameterError(
                f"density must lie in (0, {MAX_PACKING_DENSITY}] (random close packing), "
                f"got {self.density:g}"
            )
        if self.binder < 0:
            raise ParameterError(f"binder must be >= 0, got {self.binder:g}")
        if not 0.0 < self.bond_radius_ratio <= 1.0:
            raise ParameterError(
                f"bond_radius_ratio must lie in (0, 1], got {self.bond_radius_ratio:g}"
            )

    def resolved_core_radius(self) -> float:
        """The core radius r_C [m]: formula (1), or the given one when m_C = m_S = m."""
        m, mc, ms = self.mixing, self.core_mixing, self.shell_mixing
        assert ms is not None
        if math.isclose(mc, ms, rel_tol=0.0, abs_tol=_REL_TOL):
            if not (math.isclose(mc, m, rel_tol=0.0, abs_tol=_REL_TOL)):
                raise ParameterError(
                    f"core_mixing = shell_mixing = {mc:g} differs from mixing = {m:g}: "
                    "no core radius gives the wanted overall mixing ratio"
                )
            if self.core_radius is None:
                raise ParameterError(
                    "core_mixing = shell_mixing = mixing: any core radius fits, give core_radius"
                )
            rc = self.core_radius
        else:
            rc = core_radius_formula(self.radius, m, mc, ms)
            if self.core_radius is not None and not math.isclose(
                self.core_radius, rc, rel_tol=1e-9
            ):
                raise ParameterError(
                    f"core_radius {self.core_radius:g} m contradicts formula (1), which gives "
                    f"{rc:g} m for these mixing ratios; omit core_radius"
                )
        if not 0.0 < rc < self.radius:
            raise ParameterError(f"core_radius must lie in (0, radius), got {rc:g} m")
        # The core is packed on its own first (step 2): its spheres must fit inside it.
        needed = self.r_large if mc > 0.0 else self.r_small
        if rc < needed:
            raise ParameterError(
                f"core radius {rc:g} m is smaller than the radius {needed:g} m of the spheres "
                "it must hold"
            )
        return rc

    @property
    def core_fraction_large(self) -> float:
        """Number fraction a_C of large spheres in the core."""
        return number_fraction(self.core_mixing, self.r_large, self.r_small)

    @property
    def shell_fraction_large(self) -> float:
        """Number fraction a_S of large spheres in the shell."""
        assert self.shell_mixing is not None
        return number_fraction(self.shell_mixing, self.r_large, self.r_small)

    def to_dict(self) -> dict[str, float | None]:
        return dataclasses.asdict(self)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> "AgglomerateParameters":
        """Build from a mapping (e.g. a TOML table); unknown keys are an error."""
        reject_unknown_keys("agglomerate parameter", data, {f.name for f in dataclasses.fields(cls)})
        return cls(**dict(data))


@dataclass(frozen=True)
class PackingSettings:
    """Controls of the force-biased packing (dimensionless).

    Attributes
    ----------
    contraction_rate : tau, the relative decrease of the outer diameter ratio per
        iteration before the adaptive halving (Bezrukov et al.: 1e-3 fast ... 1e-7 slow).
    initial_excess : nominal density at the start divided by the target density; the
        outer diameter ratio starts at ``initial_excess**(1/3)``.
    final_excess : the outer ratio never goes below ``1 + final_excess``, so overlaps at
        the true radii are removed in a finite number of iterations.
    step : eps, the fraction of a pair's overlap removed per iteration (0.5 in the
        original algorithm, which moves two equal spheres apart by the full overlap).
    max_iterations : iterations per stage before :class:`~wrapper.errors.PackingError`.
    core_containment : how step 2 confines the core: ``"centre"`` (default) keeps every
        core sphere's centre inside the core sphere, ``"sphere"`` the whole sphere. The
        core boundary is an interface, not a wall, in the finished agglomerate; a hard
        wall for whole spheres cannot be packed for a core of large spheres only
        (143 spheres of r1 at 0.559 in r_C = 6.35 r1 jam at 0.52-0.57).
    """

    contraction_rate: float = 2e-3
    initial_excess: float = 1.2
    final_excess: float = 2e-3
    step: float = 0.5
    max_iterations: int = 20000
    core_containment: str = "centre"

    def __post_init__(self) -> None:
        for name in ("contraction_rate", "initial_excess", "final_excess", "step"):
            object.__setattr__(self, name, check_number(name, getattr(self, name)))
        object.__setattr__(
            self, "max_iterations", check_integer("max_iterations", self.max_iterations, 1)
        )
        if not 0.0 < self.contraction_rate < 1.0:
            raise ParameterError("contraction_rate must lie in (0, 1)")
        if self.initial_excess < 1.0:
            raise ParameterError("initial_excess must be >= 1")
        if not 0.0 < self.final_excess < 0.1:
            raise ParameterError("final_excess must lie in (0, 0.1)")
        if not 0.0 < self.step <= 1.0:
            raise ParameterError("step must lie in (0, 1]")
        if self.core_containment not in ("centre", "sphere"):
            raise ParameterError(
                f"core_containment must be 'centre' or 'sphere', got {self.core_containment!r}"
            )

    def to_dict(self) -> dict[str, float | int]:
        return dataclasses.asdict(self)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> "PackingSettings":
        reject_unknown_keys("packing setting", data, {f.name for f in dataclasses.fields(cls)})
        return cls(**dict(data))


#: The readings of the paper's bond-network choices (Section 2.2) that NetworkSettings
#: offers; the first of each is the default. docs/microstructure.md compares them.
BINDER_VOLUMES = ("exact", "free_length", "gap")
CONNECTIVITY_METRICS = ("surface", "centre")
THRESHOLD_RULES = ("closest", "at_most")
#: Whose radius the bond radius R_B = r_B x r is taken of (``NetworkSettings.bond_radius``).
BOND_RADIUS_RULES = ("smaller", "mean")


@dataclass(frozen=True)
class NetworkSettings:
    """The choices of the bond network that the paper leaves open (Section 2.2).

    Attributes
    ----------
    binder_volume : what "the volume of a bond" is when the total is matched to b times
        the particle volume. ``"exact"`` (default): the part of the cylinder of radius R_B
        between the two centres that lies outside both spheres. ``"free_length"``:
        pi R_B^2 times the length between the two cap planes,
        ``L - sqrt(r_i^2 - R_B^2) - sqrt(r_j^2 - R_B^2)`` (MUSEN's bond length). ``"gap"``:
        pi R_B^2 times the surface gap ``L - r_i - r_j``.
    connectivity : the length whose total the connectivity bonds keep minimal (the
        minimum spanning tree's weights): ``"surface"`` (default) the surface distance
        ``L - r_i - r_j``, ``"centre"`` the centre distance ``L``.
    threshold : how l* is chosen among the steps of the binder volume V(l):
        ``"closest"`` (default) the one whose total is closest to the target,
        ``"at_most"`` the largest l whose total does not exceed it.
    bond_radius : the radius R_B = r_B x r a bond takes r from: ``"smaller"`` (default,
        the paper's "smaller particle radius") the smaller of its two spheres, ``"mean"``
        their mean (a reading for two sizes where a large-small bond is then thicker).
    """

    binder_volume: str = "exact"
    connectivity: str = "surface"
    threshold: str = "closest"
    bond_radius: str = "smaller"

    def __post_init__(self) -> None:
        for name, allowed in (("binder_volume", BINDER_VOLUMES), ("connectivity", CONNECTIVITY_METRICS),
                              ("threshold", THRESHOLD_RULES), ("bond_radius", BOND_RADIUS_RULES)):
            value = getattr(self, name)
            if not isinstance(value, str) or value not in allowed:
                raise ParameterError(
                    f"network {name} must be one of {', '.join(repr(a) for a in allowed)}, got {value!r}"
                )

    @property
    def is_default(self) -> bool:
        return self == NetworkSettings()

    def to_dict(self) -> dict[str, str]:
        data = dataclasses.asdict(self)
        # Added after the first studies with network choices: left out at its default, so
        # their agglomerates keep their keys (and run ids).
        if data["bond_radius"] == "smaller":
            del data["bond_radius"]
        return data

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> "NetworkSettings":
        """Build from a mapping (e.g. a TOML ``[network]`` table); unknown keys are an error."""
        if not isinstance(data, Mapping):
            raise ParameterError("network settings must be a table")
        reject_unknown_keys("network setting", data, {f.name for f in dataclasses.fields(cls)})
        return cls(**dict(data))
