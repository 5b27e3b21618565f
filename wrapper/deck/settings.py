"""Settings of a compression simulation: materials, contacts, bonds, platens, loading.

Everything is SI (m, kg, s, N, Pa). The paper gives the glass particles and the HPMC binder
(Table 1); every other value is a documented default the paper leaves open (see
``docs/compression.md``), configurable from a TOML file with the sections ``[particles]``,
``[binder]``, ``[contact]``, ``[wall]`` and ``[compression]``.

Only numbers (and booleans for switches) are accepted: these values end up in a LAMMPS
deck, and LAMMPS has a ``shell`` command, so no text may pass.

This module holds the settings and their validation; the profiles they are read on top of
are ``wrapper.deck.profiles``; how records of earlier code read, and what of the settings
a run's id is made of, ``wrapper.deck.records``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from wrapper.deck.profiles import PROFILES, move_to_profile, profile_tables
from wrapper.errors import ParameterError
from wrapper.microstructure.parameters import check_integer, check_number, reject_unknown_keys


def _check_fields(obj: Any, positive: tuple[str, ...] = (), fractions: tuple[str, ...] = ()) -> None:
    """Coerce every float field to float (rejecting text); check simple ranges."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if f.type in ("float", float):
            object.__setattr__(obj, f.name, check_number(f.name, value))
        elif f.type in ("float | None",) and value is not None:
            object.__setattr__(obj, f.name, check_number(f.name, value))
        elif f.type in ("bool", bool):
            if not isinstance(value, bool):
                raise ParameterError(f"{f.name} must be true or false, got {value!r}")
        elif f.type in ("int", int):
            object.__setattr__(obj, f.name, check_integer(f.name, value, 0))
    for name in positive:
        value = getattr(obj, name)
        if value is not None and value <= 0:
            raise ParameterError(f"{name} must be > 0, got {value:g}")
    for name in fractions:
        value = getattr(obj, name)
        if not 0.0 <= value <= 1.0:
            raise ParameterError(f"{name} must lie in [0, 1], got {value:g}")


#: Bond breakage rules (``binder.breakage_rule``), see :class:`BinderMaterial`: each bond
#: model breaks by its own (the setting says which, so that run records name it).
BREAKAGE_RULES = ("sum", "musen")
#: Bond models (``binder.bond_model``), see :class:`BinderMaterial`.
BOND_MODELS = ("bpm/rotational", "musen/elastic")
#: Rolling resistance models (``contact.rolling_model``), see :class:`ContactSettings`.
ROLLING_MODELS = ("sds", "musen/rolling")
#: Twisting resistance at contacts (``contact.twisting_model``), see :class:`ContactSettings`.
TWISTING_MODELS = ("marshall", "none")
#: Contact laws of the sphere pairs and the platens: MUSEN's Hertz-Mindlin compiled
#: (``pair_style musen/hertz-mindlin``, ``fix musen/wall``) or LAMMPS's ``granular``.
CONTACT_MODELS = ("musen/hertz-mindlin", "granular")
#: DEM engines that run a compression (``compression.engine``).
ENGINES = ("lammps", "musen")


def _choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    """A setting that picks one of a fixed set of names (it never reaches a deck as text)."""
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(f"{name} must be one of {', '.join(choices)}, got {value!r}")


def _poisson(name: str, value: float) -> None:
    if not -1.0 < value < 0.5:
        raise ParameterError(f"{name} must lie in (-1, 0.5), got {value:g}")


class _FromMapping:
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]):
        if not isinstance(data, Mapping):
            raise ParameterError(f"[{cls.section}] must be a table")  # type: ignore[attr-defined]
        reject_unknown_keys(
            f"[{cls.section}]", data, {f.name for f in dataclasses.fields(cls)}  # type: ignore[attr-defined]
        )
        return cls(**dict(data))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)  # type: ignore[call-overload]


#: The fastest platen a LAMMPS compression accepts [m/s]: a quasi-static test (the default
#: is 0.5 m/s, docs/convergence.md measures 0.02-1 m/s); a faster platen is an impact.
MAX_PLATEN_SPEED = 100.0
#: The fastest impact accepted [m/s]: elastic Hertz contacts and bonds of rigid spheres
#: hold well below the particles' speed of sound (sqrt(E/rho), 4.9 km/s for glass); the
#: studies go to 80 m/s.
MAX_IMPACT_VELOCITY = 1000.0

@dataclass(frozen=True)
class ParticleMaterial(_FromMapping):
    """Primary particles: glass (paper, Table 1)."""

    section = "particles"
    density: float = 2500.0  # kg/m^3
    youngs_modulus: float = 6e10  # Pa
    poisson_ratio: float = 0.21

    def __post_init__(self) -> None:
        _check_fields(self, positive=("density", "youngs_modulus"))
        _poisson("poisson_ratio", self.poisson_ratio)

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


@dataclass(frozen=True)
class BinderMaterial(_FromMapping):
    """The binder of the solid bonds: HPMC (paper, Table 1).

    ``poisson_ratio`` and ``damping_ratio`` are not in the paper. ``damping_ratio`` is the
    fraction of the critical damping of each bond's own spring-mass system applied to its
    four modes (LAMMPS gn, gs, gr, gt) of ``bpm/rotational``; MUSEN's elastic bond (the
    default) has none.

    The defaults are MUSEN's elastic bond as the paper's engine computes it
    (``bond_model = "musen/elastic"``, ``breakage_rule = "musen"``, no damping); the
    profile ``lammps`` gives LAMMPS's stock bond instead (``bpm/rotational``, its own
    breakage sum, damping 0.1).

    ``breakage_rule`` (see :data:`BREAKAGE_RULES`) names the bond model's own rule:
    ``"sum"``, LAMMPS's for ``bpm/rotational``, one linear sum of four ratios
    ``Fr/Fcr + |Fs|/Fcs + |Tb|/Tcb + |Tt|/Tct >= 1``; ``"musen"``, MUSEN's (the paper's) for
    ``musen/elastic``: the normal stress with bending ``Fn/A + |Mb| R_B/I >= sigma`` *or*
    the shear stress with twisting ``|Fs|/A + |Mt| R_B/J >= tau`` (compression offsets
    bending), both checked in every step inside LAMMPS.

    ``bond_model`` (see :data:`BOND_MODELS`): ``"bpm/rotational"`` is LAMMPS's stock
    bonded-particle bond (Wang's total rotation, damped by ``damping_ratio``, broken by
    the sum); ``"musen/elastic"`` is MUSEN's ``ModelSBElastic`` compiled into LAMMPS
    (``wrapper/run/lammps/plugin``): incremental forces and moments, no damping, MUSEN's
    two criteria. It needs ``breakage_rule = "musen"`` and ``damping_ratio = 0``.
    """

    section = "binder"
    youngs_modulus: float = 4e8  # Pa
    poisson_ratio: float = 0.3
    normal_strength: float = 5e7  # Pa
    tangential_strength: float = 5e7  # Pa
    damping_ratio: float = 0.0
    breakage_rule: str = "musen"
    bond_model: str = "musen/elastic"

    def __post_init__(self) -> None:
        _check_fields(self, positive=("youngs_modulus", "normal_strength", "tangential_strength"))
        _poisson("poisson_ratio", self.poisson_ratio)
        if self.damping_ratio < 0:
            raise ParameterError(f"damping_ratio must be >= 0, got {self.damping_ratio:g}")
        _choice("breakage_rule", self.breakage_rule, BREAKAGE_RULES)
        _choice("bond_model", self.bond_model, BOND_MODELS)
        if self.bond_model == "bpm/rotational" and self.breakage_rule != "sum":
            # (MUSEN's rule around bpm/rotational was the driver's, in the retired profile musen.)
            raise ParameterError("bond_model = \"bpm/rotational\" breaks by LAMMPS's sum: set breakage_rule = "
                                 f"\"sum\" (got {self.breakage_rule!r}; MUSEN's rule is bond_model = "
                                 "\"musen/elastic\", the default)")
        if self.bond_model == "musen/elastic":
            if self.breakage_rule != "musen":
                raise ParameterError("bond_model = \"musen/elastic\" breaks by MUSEN's rule: set breakage_rule = "
                                     f"\"musen\" (got {self.breakage_rule!r}, a rule of bpm/rotational)")
            if self.damping_ratio != 0:
                raise ParameterError("bond_model = \"musen/elastic\" has no bond damping (MUSEN's elastic bond): "
                                     f"set damping_ratio = 0 (got {self.damping_ratio:g})")

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


@dataclass(frozen=True)
class ContactSettings(_FromMapping):
    """Hertz-Mindlin contacts between spheres and with the platens (not in the paper).

    Defaults from MUSEN's glass example: restitution 0.9, sliding friction 0.45, rolling
    friction 0.05. ``rolling_friction`` has MUSEN's meaning (torque limit mu_r |F_n| r);
    LAMMPS limits the rolling torque to mu R* |F_n| with R* the effective radius, so the
    deck passes 2 mu_r (exact for equal spheres). The rolling spring of LAMMPS's ``sds``
    model needs a stiffness [N/m] and a damping ratio of its own.

    ``spin_drag`` (c, 0 by default) adds a viscous torque ``-gamma omega`` on every
    sphere (LAMMPS ``fix viscous/sphere``) with ``gamma = c I / dt``, I its moment of
    inertia: a fraction c of each sphere's spin is taken away per time step. It stands in
    for MUSEN's rolling resistance, a torque ``mu_r |F_n| r`` against each sphere's own
    angular velocity at every contact, which LAMMPS cannot express: at the paper's values
    it changes a loaded sphere's spin by ``mu_r r sum|F_n| dt / I`` ~ 1e3 rad/s in one step,
    far more than the spin it opposes, so MUSEN's loaded spheres (and fragments) barely
    turn. Measured, it holds MUSEN's fragments in place but also keeps unloaded ones from
    turning, where MUSEN's do (docs/compression.md); the default's ``rolling_model =
    "musen/rolling"`` is MUSEN's torque itself.

    ``rolling_model`` (see :data:`ROLLING_MODELS`; the default ``"musen/rolling"``):
    ``"sds"`` is LAMMPS's spring-slider on the relative rolling of two spheres (capped at
    ``2 mu_r R* |F_n|``); ``"musen/rolling"`` is MUSEN's torque ``mu_r |F_n| r`` against
    each sphere's own spin at every contact, computed inside LAMMPS in every step from each
    contact's Hertz normal force (the compiled ``fix musen/rolling``,
    ``wrapper/run/lammps/plugin``), with LAMMPS's own rolling resistance off.

    ``twisting_model`` (:data:`TWISTING_MODELS`): ``"marshall"`` is LAMMPS's twisting
    friction at contacts (its stiffness, damping and limit from the tangential model);
    ``"none"`` leaves twisting free, as MUSEN's Hertz-Mindlin does. ``tangential_damping``
    is LAMMPS's ``mindlin`` damping scale: the tangential damping coefficient as a multiple
    of the normal one (LAMMPS's 1.0; MUSEN's ``sqrt(4 G*/E*)`` is 0.94 for glass).
    ``model`` (:data:`CONTACT_MODELS`): ``"musen/hertz-mindlin"`` (the default) is MUSEN's
    Hertz-Mindlin as MUSEN computes it, compiled (``pair_style musen/hertz-mindlin`` and
    ``fix musen/wall``: its damping of both components from the restitution, its tangential
    overlap update, the sliding limit, no twisting friction), with MUSEN's rolling
    resistance in the same pass (``rolling_model`` stays ``"musen/rolling"``; the LAMMPS-only
    ``twisting_model``, ``tangential_damping``, ``rolling_stiffness`` and
    ``rolling_damping_ratio`` do not apply to it); ``"granular"`` is LAMMPS's ``pair_style
    granular`` and ``wall/gran`` fixes (hertz/material, mindlin, twisting marshall), the
    default before (profile ``granular``).

    ``rolling_cap`` (``rolling_model = "musen/rolling"``, either contact model): MUSEN's torque has a constant size
    and the sign of the spin, so on a sphere whose spin it can stop within one step it
    overshoots and chatters (the spin frozen at an arbitrary value, the torque flipping every
    step); MUSEN does the same (it has no cap). ``true`` caps a sphere's rolling torques of a
    step, from its contacts and the platens together, so that they at most stop its spin
    (|T| dt <= I |w|, I = 2/5 m r^2). Default ``false``: MUSEN's model as MUSEN computes it.
    """

    section = "contact"
    model: str = "musen/hertz-mindlin"
    restitution: float = 0.9
    friction: float = 0.45
    rolling_friction: float = 0.05
    rolling_stiffness: float = 1e5  # N/m
    rolling_damping_ratio: float = 0.5
    spin_drag: float = 0.0
    rolling_model: str = "musen/rolling"
    rolling_cap: bool = False
    twisting_model: str = "marshall"
    tangential_damping: float = 1.0

    def __post_init__(self) -> None:
        _check_fields(self, positive=("rolling_stiffness",))
        if not 0.0 < self.restitution <= 1.0:
            raise ParameterError(f"restitution must lie in (0, 1], got {self.restitution:g}")
        _choice("model", self.model, CONTACT_MODELS)
        _choice("rolling_model", self.rolling_model, ROLLING_MODELS)
        _choice("twisting_model", self.twisting_model, TWISTING_MODELS)
        if self.model == "musen/hertz-mindlin" and self.rolling_model != "musen/rolling":
            raise ParameterError(f"contact.model = \"musen/hertz-mindlin\" computes MUSEN's rolling resistance in the "
                                 f"contact itself (rolling_model = \"musen/rolling\"); rolling_model = "
                                 f"{self.rolling_model!r} needs contact.model = \"granular\" (profile granular or lammps)")
        if not isinstance(self.rolling_cap, bool):
            raise ParameterError(f"rolling_cap must be true or false, got {self.rolling_cap!r}")
        if self.rolling_cap and self.rolling_model != "musen/rolling":
            raise ParameterError("rolling_cap applies to rolling_model = \"musen/rolling\" (the compiled rolling)")
        if not 0.0 <= self.spin_drag < 1.0:
            raise ParameterError(f"spin_drag must lie in [0, 1) (a fraction per step), got {self.spin_drag:g}")
        for name in ("friction", "rolling_friction", "rolling_damping_ratio", "tangential_damping"):
            if getattr(self, name) < 0:
                raise ParameterError(f"{name} must be >= 0, got {getattr(self, name):g}")


@dataclass(frozen=True)
class WallMaterial(_FromMapping):
    """The two platens (not in the paper): steel by default."""

    section = "wall"
    youngs_modulus: float = 2.1e11  # Pa
    poisson_ratio: float = 0.3

    def __post_init__(self) -> None:
        _check_fields(self, positive=("youngs_modulus",))
        _poisson("poisson_ratio", self.poisson_ratio)


@dataclass(frozen=True)
class CompressionSettings(_FromMapping):
    """The loading: the upper platen moves down at constant speed.

    Attributes
    ----------
    speed : platen speed [m/s]. Default 0.5 m/s (docs/convergence.md): the breakage force is
        within 1 % of 0.1 m/s at every speed tried; energy and deformation at breakage
        scatter from run to run more than any speed moves their means, and at 1 m/s the
        post-peak force drop visibly lags behind the platen.
    max_deformation : stop when platen travel / initial height reaches this [-].
    timestep : time step [s]; ``None``: ``timestep_factor`` x the smaller of the Rayleigh
        time step of the smallest sphere and the bonds' oscillation time.
    timestep_factor : safety factor of the automatic time step [-]. Default 0.4: the
        breakage force moves by < 1 % against 0.2 and 0.1 (docs/convergence.md).
    sample_deformation : deformation between two recorded samples [-] (force curve rows).
    early_stop : stop once the agglomerate counts as broken and the deformation has passed
        the breakage point by ``early_stop_margin``.
    early_stop_margin : deformation past the breakage point before an early stop [-]. The
        characteristics depend only on the samples up to the first broken one, so any
        margin >= 0 gives the same results; the margin only shows the drop in force.png.
    dump_every : write OVITO-readable sphere and bond dumps every N steps (0: none).
    platen_gap : initial gap [m] between each platen and the agglomerate (0: touching);
        the run then travels the gap plus ``max_deformation`` x the initial height.
    engine : ``"lammps"`` (the default: the ``lammps`` Python module) or ``"musen"``
        (MUSEN's CMUSEN, where it is on PATH: ``wrapper.run.musen.cmusen``; LAMMPS-only settings
        such as bond damping, the rolling spring and the breakage rule do not reach it).
    profile : the named set of settings these were built on (:mod:`wrapper.deck.profiles`);
        a label, chosen when the settings are read (``profile = "lammps"`` in a config
        file or a study's ``[compression]`` table, ``--profile`` on the command line).
    """

    section = "compression"
    speed: float = 0.5
    max_deformation: float = 0.35
    timestep: float | None = None
    timestep_factor: float = 0.4
    sample_deformation: float = 1e-4
    early_stop: bool = False
    early_stop_margin: float = 0.005
    dump_every: int = 0
    platen_gap: float = 0.0
    engine: str = "lammps"
    profile: str = "default"

    def __post_init__(self) -> None:
        _check_fields(
            self, positive=("speed", "timestep", "timestep_factor", "sample_deformation")
        )
        _choice("engine", self.engine, ENGINES)
        if self.engine == "musen" and self.early_stop:
            raise ParameterError("early_stop is not available with engine = \"musen\": CMUSEN runs its job to "
                                 "max_deformation; set early_stop = false (or --set compression.early_stop=false "
                                 "for a study)")
        _choice("profile", self.profile, tuple(PROFILES))
        if self.engine == "lammps" and self.speed > MAX_PLATEN_SPEED:  # (as the impact velocity)
            raise ParameterError(f"platen speed {self.speed:.4g} m/s is above the {MAX_PLATEN_SPEED:g} m/s a "
                                 f"compression supports (a quasi-static test: 0.5 m/s by default; faster is an "
                                 f"impact, `coreshell impact`)")
        if self.platen_gap < 0:
            raise ParameterError(f"platen_gap must be >= 0 m, got {self.platen_gap:g}")
        if not 0.0 < self.max_deformation < 1.0:
            raise ParameterError(f"max_deformation must lie in (0, 1), got {self.max_deformation:g}")
        if self.timestep_factor > 1.0:
            raise ParameterError(f"timestep_factor must be <= 1, got {self.timestep_factor:g}")
        if self.sample_deformation >= self.max_deformation:
            raise ParameterError("sample_deformation must be smaller than max_deformation")
        if self.early_stop_margin < 0:
            raise ParameterError(f"early_stop_margin must be >= 0, got {self.early_stop_margin:g}")


@dataclass(frozen=True)
class ImpactSettings(_FromMapping):
    """The impact test (``coreshell impact``): the agglomerate thrown at a fixed plane target.

    The target is the ``[wall]`` material (steel by default); contacts and bonds are those
    of the compression.

    Attributes
    ----------
    velocity : impact velocity [m/s] of every sphere at the start.
    angle : angle of the velocity from the target's normal [degree], in [0, 90).
    gravity : gravitational acceleration [m/s^2] towards the target; 0 (the default) is off.
    target_gap : gap [m] between the lowest sphere and the target at the start.
    settle_time : the run ends once no sphere has touched the target and no bond has
        broken for this long [s] (after the first contact), checked every ``sample_time``
        x 10; run.json says so (``stop_reason = "settled"``).
    max_time : the run ends at this time [s] at the latest (``stop_reason = "max_time"``).
    sample_time : time between two recorded samples [s].
    timestep : time step [s]; ``None``: the smaller of the compression's automatic rule
        (``timestep_factor`` x the Rayleigh and bond limits) and the Hertz contact time of
        the smallest sphere on the target at the impact velocity over ``contact_steps``.
    timestep_factor : safety factor of the Rayleigh and bond limits [-].
    contact_steps : steps per Hertz contact duration of the smallest sphere [-].
    """

    section = "impact"
    velocity: float = 20.0  # m/s
    angle: float = 0.0  # degree
    gravity: float = 0.0  # m/s^2
    target_gap: float = 1e-6  # m
    settle_time: float = 1e-4  # s
    max_time: float = 2e-3  # s
    sample_time: float = 1e-6  # s
    timestep: float | None = None
    timestep_factor: float = 0.4
    contact_steps: int = 50

    def __post_init__(self) -> None:
        _check_fields(self, positive=("velocity", "settle_time", "max_time", "sample_time", "timestep",
                                      "timestep_factor", "target_gap"))
        if not 0.0 <= self.angle < 90.0:
            raise ParameterError(f"angle must lie in [0, 90) degrees, got {self.angle:g}")
        if self.gravity < 0:
            raise ParameterError(f"gravity must be >= 0 m/s^2 (it points at the target), got {self.gravity:g}")
        if self.timestep_factor > 1.0:
            raise ParameterError(f"timestep_factor must be <= 1, got {self.timestep_factor:g}")
        if self.contact_steps < 1:
            raise ParameterError(f"contact_steps must be >= 1, got {self.contact_steps}")
        if self.sample_time >= self.max_time or self.settle_time >= self.max_time:
            raise ParameterError("sample_time and settle_time must be shorter than max_time")
        if self.velocity > MAX_IMPACT_VELOCITY:  # (here, not only at render: a study's swept
            # velocities are refused when it is planned, not run by run)
            raise ParameterError(f"impact velocity {self.velocity:.4g} m/s is above the {MAX_IMPACT_VELOCITY:g} m/s "
                                 f"this model supports (elastic contacts of rigid spheres: far below the particles' "
                                 f"speed of sound, sqrt(E/rho), 4.9 km/s for glass)")


@dataclass(frozen=True)
class SimulationSettings:
    """All settings of one compression or impact, grouped as in the TOML file."""

    particles: ParticleMaterial = field(default_factory=ParticleMaterial)
    binder: BinderMaterial = field(default_factory=BinderMaterial)
    contact: ContactSettings = field(default_factory=ContactSettings)
    wall: WallMaterial = field(default_factory=WallMaterial)
    compression: CompressionSettings = field(default_factory=CompressionSettings)
    impact: ImpactSettings = field(default_factory=ImpactSettings)

    _SECTIONS = {
        "particles": ParticleMaterial,
        "binder": BinderMaterial,
        "contact": ContactSettings,
        "wall": WallMaterial,
        "compression": CompressionSettings,
        "impact": ImpactSettings,
    }

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> "SimulationSettings":
        """Settings from TOML-like tables, on top of the profile they name
        (:func:`wrapper.deck.profiles.profile_tables`); every value given explicitly
        replaces the profile's."""
        return cls._from_tables(profile_tables(data, set(cls._SECTIONS)))

    @classmethod
    def _from_tables(cls, tables: Mapping[str, Mapping[str, Any]]) -> "SimulationSettings":
        return cls(**{k: cls._SECTIONS[k].from_mapping(v) for k, v in tables.items()})

    def replace(self, section: str, **changes: Any) -> "SimulationSettings":
        """A copy with some values of one section changed (validated again)."""
        current = getattr(self, section).to_dict()
        reject_unknown_keys(f"[{section}]", changes, set(current))
        if section == "compression" and "profile" in changes and changes["profile"] != current["profile"]:
            raise ParameterError("a profile is chosen when settings are read (profile = ... in the config "
                                 "or the study's [compression] table, or --profile), or with with_profile()")
        new = self._SECTIONS[section](**{**current, **changes})
        return dataclasses.replace(self, **{section: new})

    def with_profile(self, name: str) -> "SimulationSettings":
        """The same settings on another profile: every value that is the current
        profile's (or the default, where the profile does not set it) becomes the new
        profile's; values set explicitly stay. What ``--set compression.profile=lammps``
        does to a shipped study."""
        if name == self.compression.profile:
            return self
        return self._from_tables(move_to_profile(self.to_dict(), type(self)().to_dict(), name))

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k).to_dict() for k in self._SECTIONS}


def unit_direction(direction: Any) -> tuple[float, float, float]:
    """Validate a compression direction (three numbers, not all zero) and normalise it."""
    if isinstance(direction, (str, bytes)) or not hasattr(direction, "__len__") or len(direction) != 3:
        raise ParameterError(f"direction must be three numbers, got {direction!r}")
    d = [check_number("direction", v) for v in direction]
    scale = max(abs(v) for v in d)
    if scale == 0.0:
        raise ParameterError("direction must not be the zero vector")
    if not 1e-150 < scale < 1e150:
        # Scaled by the largest component first: the squares of 1e308 (1e-200) overflow
        # (underflow). Only there, so that every other direction keeps its bits (run ids).
        d = [v / scale for v in d]
    norm = math.sqrt(sum(v * v for v in d))
    return (d[0] / norm, d[1] / norm, d[2] / norm)
