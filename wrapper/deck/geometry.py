"""Where and when a test happens, whatever engine runs it (SI units).

``compression_geometry``: the agglomerate turned so that the compression direction is +z,
the lower platen at its lowest point and the upper one at its highest (each
``platen_gap`` away), the time step, the run's length and its sampling.
``impact_geometry``: the agglomerate turned so that the impact direction is -z, the
target plane ``target_gap`` below it, the initial velocity, the time step (the Hertz
contact time on the target among its limits), the longest run, the sampling and the stop
rule's quiet time in steps.

A run is a loop of equal chunks of whole samples (:data:`SAMPLES_PER_CHUNK`): its
progress and its stop rules are looked at between chunks. Each engine renders its input
from these (``wrapper.run.lammps.deck``, ``wrapper.run.musen.scene``); ``meta()`` is what
``run.json`` records of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wrapper.deck.physics import (
    BondCoefficients,
    bond_coefficients,
    bond_timestep,
    hertz_contact_time,
    hertz_estar,
    rayleigh_timestep,
    rotation_to_z,
    sphere_mass,
)
from wrapper.deck.settings import SimulationSettings, unit_direction
from wrapper.errors import ParameterError
from wrapper.microstructure.agglomerate import Agglomerate

#: The fewest time steps a run may have: fewer (a time step longer than the compression or
#: the impact's max_time) resolve nothing.
MIN_STEPS = 10
#: Steps of one chunk, in samples: progress and the stop rules are looked at between chunks.
SAMPLES_PER_CHUNK = 10


def agglomerate_bonds(agg: Agglomerate, settings: SimulationSettings) -> BondCoefficients:
    """The beam mapping, limits and damping of the agglomerate's bonds."""
    radii = agg.radii
    i, j = agg.bonds.T if len(agg.bonds) else (np.empty(0, int), np.empty(0, int))
    return bond_coefficients(agg.bond_radii, agg.bond_lengths, radii[i], radii[j], settings.binder,
                             settings.particles)


def step_limits(agg: Agglomerate, settings: SimulationSettings) -> tuple[float, float]:
    """(the Rayleigh time step of the smallest sphere [s], the shortest bond oscillation
    time [s]): what the automatic time step is made of."""
    return (rayleigh_timestep(float(agg.radii.min()), settings.particles),
            bond_timestep(agglomerate_bonds(agg, settings)))


def check_timestep(timestep: float | None, dt_rayleigh: float, dt_bonds: float, dt_auto: float,
                   factor: float) -> None:
    """Refuse a given time step [s] above the stability limit the automatic one is made
    of: the smaller of the smallest sphere's Rayleigh time step and the bonds' shortest
    oscillation time sqrt(m*/K) (the automatic step is ``factor`` x it, or shorter)."""
    limit = min(dt_rayleigh, dt_bonds)
    if timestep is not None and timestep > limit:
        bonds = f"{dt_bonds:.3g} s" if math.isfinite(dt_bonds) else "none: no bonds"
        raise ParameterError(
            f"timestep {timestep:.3g} s is above the stability limit {limit:.3g} s (the smaller of the smallest "
            f"sphere's Rayleigh time step, {dt_rayleigh:.3g} s, and the bonds' shortest oscillation time sqrt(m/k), "
            f"{bonds}); the automatic time step is {factor:g} x that limit or less ({dt_auto:.3g} s here)")


@dataclass(frozen=True)
class Geometry:
    """What every test has: the agglomerate turned into the test's frame, the time step
    and its limits [s], the sampling and the loop of chunks [steps]."""

    direction: tuple[float, float, float]  # in the agglomerate's frame
    rotation: np.ndarray  # (3, 3): positions @ rotation.T are the test frame's
    positions: np.ndarray  # (n, 3) [m], in the test's frame
    n_atoms: int
    n_bonds: int
    timestep: float
    timestep_auto: float
    timestep_rayleigh: float
    timestep_bonds: float
    sample_every: int
    chunk: int
    n_chunks: int

    @property
    def steps(self) -> int:
        """The most steps the run has: whole chunks."""
        return self.n_chunks * self.chunk

    def _meta(self) -> dict[str, Any]:
        return {"direction": list(self.direction), "rotation": self.rotation.tolist(), "timestep": self.timestep,
                "timestep_auto": self.timestep_auto, "timestep_rayleigh": self.timestep_rayleigh,
                "timestep_bonds": self.timestep_bonds, "sample_every": self.sample_every, "chunk": self.chunk,
                "n_chunks": self.n_chunks, "n_atoms": self.n_atoms, "n_bonds": self.n_bonds}


@dataclass(frozen=True)
class CompressionGeometry(Geometry):
    """The compression between two platens perpendicular to z; the upper one moves down at
    ``speed`` [m/s]. Heights in m: the agglomerate's initial height and the platens'."""

    height: float
    z_bottom: float
    z_top: float
    platen_gap: float
    speed: float
    max_deformation: float

    @property
    def travel(self) -> float:
        """Platen travel [m] of the whole run (whole chunks)."""
        return self.steps * self.speed * self.timestep

    def meta(self) -> dict[str, Any]:
        return {**self._meta(), "steps": self.steps, "z_bottom": self.z_bottom, "z_top": self.z_top,
                "height": self.height, "speed": self.speed, "max_travel": self.travel,
                "platen_gap": self.platen_gap}


def compression_geometry(agg: Agglomerate, settings: SimulationSettings, direction: Any = (0.0, 0.0, 1.0), *,
                         steps: int | None = None, sample_every: int | None = None) -> CompressionGeometry:
    """Compressing ``agg`` along ``direction`` (its own frame; it becomes +z). ``steps``
    and ``sample_every`` fix the run length and sampling instead of deriving them from the
    deformation (the validation cases use these)."""
    d = unit_direction(direction)
    comp = settings.compression
    rotation = rotation_to_z(d)
    positions = agg.positions @ rotation.T
    radii = agg.radii
    gap = comp.platen_gap
    height = float(np.max(positions[:, 2] + radii) - np.min(positions[:, 2] - radii))
    z_bottom = float(np.min(positions[:, 2] - radii)) - gap
    z_top = float(np.max(positions[:, 2] + radii)) + gap

    dt_rayleigh, dt_bonds = step_limits(agg, settings)
    dt_auto = comp.timestep_factor * min(dt_rayleigh, dt_bonds)
    check_timestep(comp.timestep, dt_rayleigh, dt_bonds, dt_auto, comp.timestep_factor)
    timestep = comp.timestep if comp.timestep is not None else dt_auto

    travel = comp.max_deformation * height + 2.0 * gap
    if steps is None:
        if travel / (comp.speed * timestep) < MIN_STEPS:
            raise ParameterError(
                f"the compression would last {travel / (comp.speed * timestep):.3g} time steps of {timestep:.3g} s "
                f"({travel:.3g} m of platen travel at {comp.speed:g} m/s), fewer than {MIN_STEPS}: give a "
                f"shorter timestep, a slower speed or a larger max_deformation")
        steps = int(math.ceil(travel / (comp.speed * timestep)))
    if sample_every is None:
        sample_every = max(1, int(round(comp.sample_deformation * height / (comp.speed * timestep))))
    # Whole chunks of whole samples, so the last recorded sample is the last step.
    chunk = sample_every * SAMPLES_PER_CHUNK
    return CompressionGeometry(
        direction=d, rotation=rotation, positions=positions, n_atoms=len(radii), n_bonds=len(agg.bonds),
        timestep=timestep, timestep_auto=dt_auto, timestep_rayleigh=dt_rayleigh, timestep_bonds=dt_bonds,
        sample_every=sample_every, chunk=chunk, n_chunks=max(1, int(math.ceil(steps / chunk))),
        height=height, z_bottom=z_bottom, z_top=z_top, platen_gap=gap, speed=comp.speed,
        max_deformation=comp.max_deformation)


@dataclass(frozen=True)
class ImpactGeometry(Geometry):
    """The impact on a fixed plane target perpendicular to z at ``z_target`` [m], below the
    agglomerate (``z_low`` to ``z_high``); every sphere starts at ``velocity_vector`` [m/s]."""

    z_low: float
    z_high: float
    z_target: float
    velocity: float
    angle: float  # degree
    velocity_vector: tuple[float, float, float]
    mass: float  # kg, of all spheres
    contact_time_smallest: float  # s
    settle_steps: int
    gravity: float

    def meta(self) -> dict[str, Any]:
        return {**self._meta(), "velocity": self.velocity, "angle": self.angle,
                "velocity_vector": list(self.velocity_vector),
                "mass_specific_energy": 0.5 * self.velocity**2,  # J/kg
                "mass": self.mass, "kinetic_energy": float(0.5 * self.mass * self.velocity**2),
                "contact_time_smallest": self.contact_time_smallest, "max_steps": self.steps,
                "settle_steps": self.settle_steps, "z_target": self.z_target, "height": self.z_high - self.z_low,
                "gravity": self.gravity}


def impact_geometry(agg: Agglomerate, settings: SimulationSettings,
                    direction: Any = (0.0, 0.0, -1.0)) -> ImpactGeometry:
    """Throwing ``agg`` with ``direction`` (its own frame; it becomes -z) at the target."""
    d = unit_direction(direction)
    imp, part = settings.impact, settings.particles
    rotation = rotation_to_z(tuple(-c for c in d))
    positions = agg.positions @ rotation.T
    radii = agg.radii
    z_low = float(np.min(positions[:, 2] - radii))
    z_high = float(np.max(positions[:, 2] + radii))

    dt_rayleigh, dt_bonds = step_limits(agg, settings)
    r_min = float(radii.min())
    wall_estar = hertz_estar(part.youngs_modulus, part.poisson_ratio, settings.wall.youngs_modulus,
                             settings.wall.poisson_ratio)
    contact_time = hertz_contact_time(float(sphere_mass(r_min, part.density)), r_min, wall_estar, imp.velocity)
    dt_auto = min(imp.timestep_factor * min(dt_rayleigh, dt_bonds), contact_time / imp.contact_steps)
    check_timestep(imp.timestep, dt_rayleigh, dt_bonds, dt_auto, imp.timestep_factor)
    timestep = imp.timestep if imp.timestep is not None else dt_auto
    if imp.max_time / timestep < MIN_STEPS:
        raise ParameterError(f"max_time {imp.max_time:.3g} s is {imp.max_time / timestep:.3g} time steps of "
                             f"{timestep:.3g} s, fewer than {MIN_STEPS}: give a longer max_time or a shorter timestep")

    sample_every = max(1, int(round(imp.sample_time / timestep)))
    chunk = sample_every * SAMPLES_PER_CHUNK
    angle = math.radians(imp.angle)
    v = imp.velocity * np.array([math.sin(angle), 0.0, -math.cos(angle)])
    return ImpactGeometry(
        direction=d, rotation=rotation, positions=positions, n_atoms=len(radii), n_bonds=len(agg.bonds),
        timestep=timestep, timestep_auto=dt_auto, timestep_rayleigh=dt_rayleigh, timestep_bonds=dt_bonds,
        sample_every=sample_every, chunk=chunk, n_chunks=max(1, int(math.ceil(imp.max_time / (chunk * timestep)))),
        z_low=z_low, z_high=z_high, z_target=z_low - imp.target_gap, velocity=imp.velocity, angle=imp.angle,
        velocity_vector=tuple(float(c) for c in v), mass=float(np.sum(sphere_mass(radii, part.density))),
        contact_time_smallest=contact_time, settle_steps=int(math.ceil(imp.settle_time / timestep)),
        gravity=imp.gravity)
