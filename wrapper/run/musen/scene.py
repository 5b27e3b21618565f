"""MUSEN's input for compressing an agglomerate: text scene, job script and bond map.

MUSEN (msolids/musen) is the DEM engine the paper used. Its command-line program CMUSEN
imports a text scene (``COMPONENT IMPORT_FROM_TEXT``), simulates it and exports results,
all driven by a job script. This module writes (the engine's *write*), for the same
agglomerate, settings and direction as the LAMMPS deck and with the same test geometry
(``wrapper.deck.geometry``):

``scene.txt``    the text scene, in the format that MUSEN's
                 ``Modules/SimResultsStorage/ImportFromText.cpp`` reads and
                 ``ExportAsText.cpp`` writes: one line per object, a sequence of
                 ``TAG values`` (0 id, 1 type, 5 geometry, 23 material, 24 activity
                 interval, 2 time, 12 coordinates, 15 velocity, 16 angular velocity,
                 18 force amplitude, 20 force, 31 orientation), then the scene (22 domain,
                 28 periodic boundaries, 29 anisotropy, 30 contact radius), the two
                 platens as geometries (25 name key mass free-motion rotate, 26 motion,
                 27 walls), the materials (32 key name property value ...) and their
                 interactions (33 key key property value ...). Spheres have ids 0..n-1
                 (= particles.csv ids), bonds n..n+m-1 (in bonds.csv order), then the lower
                 and the upper platen, one large triangle each.
``script.txt``   the CMUSEN job script (``templates/musen_job.txt.j2``): import, simulate
                 (Hertz-Mindlin particle-particle and particle-wall contacts, elastic bonds
                 with breakage, contacts between bonded spheres, no gravity), the force
                 monitors of both platens and the text export of the bonds' activity
                 intervals at the end.
``bondmap.csv``  ``bond_id,i,j``: MUSEN bond id -> the particles.csv ids of its spheres.

A triangular wall's three vertices go where MUSEN's importer expects them: the first as
coordinates (12), the second as the first three components of the orientation (31), the
third as angular velocity (16); the lower platen's normal points up, the upper one's down.

The script names its files relative to the folder it lies in (``./scene.txt`` ...), so the
folder can be moved; CMUSEN must then run in that folder (``wrapper.run.musen.cmusen`` does).
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import jinja2
import numpy as np

from wrapper.deck.geometry import CompressionGeometry, compression_geometry
from wrapper.deck.settings import CompressionSettings, SimulationSettings
from wrapper.errors import ParameterError
from wrapper.fileio import check_replaceable, fmt, new_stage, publish, write_text_atomic
from wrapper.microstructure.agglomerate import Agglomerate
from wrapper.microstructure.io import read_agglomerate
from wrapper.run.templating import environment

SCENE_NAME = "scene.txt"
SCRIPT_NAME = "script.txt"
BONDMAP_NAME = "bondmap.csv"
SCRIPT_TEMPLATE = "musen_job.txt.j2"
#: What CMUSEN writes when it runs the script (monitor names get ``.csv`` from MUSEN).
INIT_NAME = "init.mdem"
SIM_NAME = "sim.mdem"
FORCE_TOP_MONITOR = "force_top"
FORCE_BOTTOM_MONITOR = "force_bottom"
FINAL_BONDS_NAME = "final_bonds.txt"
CMUSEN_LOG = "cmusen.log"
#: Every file a MUSEN folder of this tool may hold (an export, then what CMUSEN adds).
MUSEN_FILES = {
    SCENE_NAME, SCRIPT_NAME, BONDMAP_NAME, INIT_NAME, SIM_NAME, CMUSEN_LOG,
    f"{FORCE_TOP_MONITOR}.csv", f"{FORCE_BOTTOM_MONITOR}.csv", FINAL_BONDS_NAME, f"{FINAL_BONDS_NAME}.gz",
}

#: MUSEN's saving interval [s] (monitor rows, the time points of sim.mdem): 2.5e-4
#: deformation at 0.5 m/s on a 8 mm agglomerate, about 1,400 force samples to 35 %.
DEFAULT_SAVING_STEP = 4e-6
#: The smallest half width [m] of the square each platen triangle covers.
PLATEN_MIN_HALF_WIDTH = 0.01
#: MUSEN's "active forever" end of an activity interval (DEFAULT_ACTIVITY_END).
ACTIVITY_END = 1e300
#: Densities [kg/m^3] of materials whose mass MUSEN never uses (only spheres get a mass,
#: ``Sphere.cpp``; the platens move as prescribed), as in the reference scenes.
BINDER_DENSITY = 1000.0
STEEL_DENSITY = 7850.0
#: Strength [Pa] that never breaks: glass and steel form no bonds.
NO_STRENGTH_LIMIT = 1e40
#: Atomic volume [m^3/mol], unused by these models; the reference scenes' value.
ATOMIC_VOLUME = 2e-05
#: Material keys and names in the scene.
GLASS, BINDER, STEEL = "GLASS", "BINDER", "STEEL"
#: Interaction pairs in MUSEN's database order.
INTERACTION_PAIRS = ((GLASS, GLASS), (GLASS, STEEL), (GLASS, BINDER), (BINDER, BINDER),
                     (BINDER, STEEL), (STEEL, STEEL))

# Object types and the constant head of an object line (see MUSEN's MUSENDefinitions.h).
_SPHERE, _SOLID_BOND, _TRIANGULAR_WALL = 1, 9, 14
# Active from t = 0 for ever, one time point at t = 0.
_ACTIVE_AT_ZERO = f"24 0 {fmt(ACTIVITY_END)} 2 0"
# At rest, no force; identity orientation (spheres).
_AT_REST = "15 0 0 0 16 0 0 0 18 0 20 0 0 0"


@dataclass(frozen=True)
class MusenTiming:
    """The times [s] of the MUSEN job, derived from the test's numbers (the LAMMPS deck's).

    ``steps`` is the number of time steps to ``max_deformation`` (plus twice the platen
    gap), as the geometry computes it before rounding up to whole chunks; ``end_time`` is
    ``steps`` x ``timestep``. The upper platen moves until ``motion_end`` (1 % past the
    end, so it still moves during MUSEN's last step); the bonds are exported from the
    saved time points in [``export_begin``, ``export_end``] around the end.
    """

    timestep: float
    steps: int
    end_time: float
    saving_step: float
    motion_end: float
    export_begin: float
    export_end: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def musen_steps(meta: dict[str, Any], compression: CompressionSettings) -> int:
    """Time steps to the final deformation: the geometry's formula without its chunking."""
    travel = compression.max_deformation * meta["height"] + 2.0 * meta["platen_gap"]
    return int(math.ceil(travel / (compression.speed * meta["timestep"])))


def musen_end_step(end_time: float, timestep: float) -> int:
    """The step at which CMUSEN stops, as its own time loop counts.

    ``CBaseSimulator::StartSimulation`` runs a first, prediction step that does not
    advance the time, then adds the time step to its current time after every step until
    that running sum reaches ``END_TIME``; its last saved state is the one there. Whether
    the sum gets there after END_TIME / dt additions or one more depends on its rounding
    (the paper-sized cases of ``../shared/musen-reference``, about 50,800 steps, take one
    more; runs of 31,641-38,170 steps of 2.5-3 mm agglomerates do not), so the loop is
    replayed here, in the same double arithmetic.
    """
    current, steps = 0.0, 0
    while current < end_time:
        current += timestep
        steps += 1
    return steps


def musen_timing(meta: dict[str, Any], compression: CompressionSettings,
                 saving_step: float = DEFAULT_SAVING_STEP) -> MusenTiming:
    """The job's times from the geometry's ``meta`` (time step, height, gap) and the loading."""
    if not (isinstance(saving_step, (int, float)) and math.isfinite(saving_step) and saving_step > 0):
        raise ParameterError(f"saving_step must be a positive number of seconds, got {saving_step!r}")
    saving_step = float(saving_step)
    timestep = meta["timestep"]
    if saving_step < timestep:
        raise ParameterError(f"saving_step {saving_step:g} s is shorter than the time step {timestep:g} s")
    steps = musen_steps(meta, compression)
    end_time = steps * timestep
    return MusenTiming(
        timestep=timestep,
        steps=steps,
        end_time=end_time,
        saving_step=saving_step,
        motion_end=end_time * 1.01,
        export_begin=end_time - 0.99 * saving_step,
        export_end=end_time + 2.0 * saving_step,
    )


def platen_half_width(positions: np.ndarray, radii: np.ndarray) -> float:
    """Half width [m] of the square a platen covers: twice the agglomerate's lateral reach
    (room for the spreading fragments), at least ``PLATEN_MIN_HALF_WIDTH``."""
    reach = float(np.max(np.abs(positions[:, :2]) + radii[:, None])) if len(radii) else 0.0
    return max(PLATEN_MIN_HALF_WIDTH, 2.0 * reach)


def _vector(v: Any) -> str:
    return " ".join(fmt(c) for c in v)


def sphere_lines(positions: np.ndarray, radii: np.ndarray) -> list[str]:
    """One line per sphere (id = particles.csv id), contact radius = radius, glass."""
    return [
        f"0 {k} 1 {_SPHERE} 5 {fmt(r)} {fmt(r)} 23 {GLASS} {_ACTIVE_AT_ZERO} 12 {_vector(x)} "
        f"{_AT_REST} 31 1 0 0 0"
        for k, (x, r) in enumerate(zip(positions, radii))
    ]


def bond_lines(agg: Agglomerate, first_id: int) -> list[str]:
    """One line per bond: spheres, diameter 2 R_B, initial length = centre distance."""
    return [
        f"0 {first_id + k} 1 {_SOLID_BOND} 5 {int(i)} {int(j)} {fmt(2.0 * rb)} {fmt(length)} 23 {BINDER} "
        f"{_ACTIVE_AT_ZERO} 12 0 0 0 {_AT_REST}"
        for k, ((i, j), rb, length) in enumerate(zip(agg.bonds, agg.bond_radii, agg.bond_lengths))
    ]


def triangle(z: float, half: float, normal_up: bool) -> tuple[tuple[float, float, float], ...]:
    """A triangle in the plane z that covers the square [-half, half]^2; its normal
    (v2 - v1) x (v3 - v1) points up or down."""
    a, b = -half, 3.0 * half
    v1, v2, v3 = (a, a, z), (b, a, z), (a, b, z)
    return (v1, v2, v3) if normal_up else (v1, v3, v2)


def wall_line(wall_id: int, vertices: tuple[tuple[float, float, float], ...]) -> str:
    """A steel triangular wall, its vertices where MUSEN's importer reads them."""
    v1, v2, v3 = vertices
    return (
        f"0 {wall_id} 1 {_TRIANGULAR_WALL} 5 23 {STEEL} {_ACTIVE_AT_ZERO} 12 {_vector(v1)} 15 0 0 0 "
        f"16 {_vector(v3)} 18 0 20 0 0 0 31 {_vector(v2)} 0"
    )


def scene_info_lines(z_bottom: float, z_top: float, half: float) -> list[str]:
    """Simulation domain (the platens' extent, +- half beyond them in z), no periodic
    boundaries, no anisotropy, no separate contact radius."""
    low = (-3.0 * half, -3.0 * half, z_bottom - half)
    high = (3.0 * half, 3.0 * half, z_top + half)
    return [f"22 {_vector(low)} {_vector(high)}", "28 0 0 0 0 0 0 0 0 0 0", "29 0", "30 0"]


def geometry_lines(name: str, key: str, wall_id: int) -> list[str]:
    """A massless geometry without free motion (its motion comes from the script)."""
    return [f"25 {name} {key} 0 0 0 0 0", "26 0 0", f"27 1 {wall_id}"]


def _compound(key: str, name: str, density: float, youngs_modulus: float, normal_strength: float,
              tangential_strength: float, poisson_ratio: float) -> str:
    # MUSEN's active properties: 0 density, 2 dynamic viscosity, 7 Young's modulus,
    # 8/9 normal/tangential strength, 10 Poisson ratio, 11 surface energy, 12 atomic volume,
    # 13 surface tension, 14 thermal expansion, 15 yield strength ("no limit", unused).
    return (
        f"32 {key} {name} 0 {fmt(density)} 2 {fmt(0.0)} 7 {fmt(youngs_modulus)} 8 {fmt(normal_strength)} "
        f"9 {fmt(tangential_strength)} 10 {fmt(poisson_ratio)} 11 0 12 {fmt(ATOMIC_VOLUME)} 13 0 14 0 15 1e40"
    )


def material_lines(settings: SimulationSettings) -> list[str]:
    """Glass spheres, binder bonds, steel platens and every interaction between them."""
    part, binder, wall, contact = settings.particles, settings.binder, settings.wall, settings.contact
    lines = [
        _compound(GLASS, "Glass", part.density, part.youngs_modulus, NO_STRENGTH_LIMIT, NO_STRENGTH_LIMIT,
                  part.poisson_ratio),
        _compound(BINDER, "Binder", BINDER_DENSITY, binder.youngs_modulus, binder.normal_strength,
                  binder.tangential_strength, binder.poisson_ratio),
        _compound(STEEL, "Steel", STEEL_DENSITY, wall.youngs_modulus, NO_STRENGTH_LIMIT, NO_STRENGTH_LIMIT,
                  wall.poisson_ratio),
    ]
    # 200 restitution, 201 sliding friction, 202 rolling friction (MUSEN's mu_r: torque
    # mu_r |Fn| r against the sphere's own rotation).
    interaction = (f"200 {fmt(contact.restitution)} 201 {fmt(contact.friction)} "
                   f"202 {fmt(contact.rolling_friction)}")
    lines += [f"33 {a} {b} {interaction}" for a, b in INTERACTION_PAIRS]
    return lines


def scene_text(agg: Agglomerate, settings: SimulationSettings, positions: np.ndarray,
               z_bottom: float, z_top: float) -> str:
    """The whole text scene for the rotated ``positions`` and the platen heights [m]."""
    n, m = agg.n_particles, len(agg.bonds)
    half = platen_half_width(positions, agg.radii)
    bottom, top = n + m, n + m + 1
    lines = sphere_lines(positions, agg.radii)
    lines += bond_lines(agg, first_id=n)
    lines += [wall_line(bottom, triangle(z_bottom, half, normal_up=True)),
              wall_line(top, triangle(z_top, half, normal_up=False))]
    lines += scene_info_lines(z_bottom, z_top, half)
    lines += geometry_lines("Bottom", "BOTTOMKEY", bottom) + geometry_lines("Top", "TOPKEY", top)
    lines += material_lines(settings)
    return "\n".join(lines) + "\n"


def bondmap_text(agg: Agglomerate) -> str:
    """``bond_id,i,j``: MUSEN's bond ids follow the spheres' ids, in bonds.csv order."""
    n = agg.n_particles
    lines = ["bond_id,i,j"] + [f"{n + k},{int(i)},{int(j)}" for k, (i, j) in enumerate(agg.bonds)]
    return "\n".join(lines) + "\n"


_PATH_PUNCTUATION = set("._-/+~@%:,")


def script_path(value: Any) -> str:
    """Jinja filter: a file path for the CMUSEN script, refused unless it is plain.

    CMUSEN reads a path as the rest of its line (a newline would start a new command) and
    splits monitor lines at white space, so only letters, digits and ``._-/+~@%:,`` pass.
    """
    if not isinstance(value, str) or not value:
        raise ParameterError(f"a CMUSEN script path must be non-empty text, got {value!r}")
    bad = sorted({c for c in value if not (c.isalnum() or c in _PATH_PUNCTUATION)})
    if bad:
        raise ParameterError(
            f"path {value!r} cannot go into a CMUSEN script: characters {''.join(bad)!r} "
            "(only letters, digits and ._-/+~@%:, are allowed; no spaces or newlines)"
        )
    return value


@lru_cache(maxsize=1)
def script_environment() -> jinja2.Environment:
    """The engines' Jinja environment (``num``, ``int``) plus the ``path`` filter.

    An overlay with its own filter table, so the decks' environment stays as it is.
    """
    base = environment()
    env = base.overlay()
    env.filters = {**base.filters, "path": script_path}
    return env


def script_text(timing: MusenTiming, speed: float, folder: str = ".") -> str:
    """The CMUSEN job script; its files are named ``folder/NAME`` (default ``./NAME``)."""
    folder = script_path(folder).rstrip("/") or "/"
    join = (lambda name: f"{folder}{name}") if folder == "/" else (lambda name: f"{folder}/{name}")
    values = dict(
        scene=join(SCENE_NAME),
        init=join(INIT_NAME),
        sim=join(SIM_NAME),
        force_top=join(FORCE_TOP_MONITOR),
        force_bottom=join(FORCE_BOTTOM_MONITOR),
        final_bonds=join(FINAL_BONDS_NAME),
        timestep=timing.timestep,
        saving_step=timing.saving_step,
        end_time=timing.end_time,
        motion_end=timing.motion_end,
        platen_velocity=-float(speed),
        export_begin=timing.export_begin,
        export_end=timing.export_end,
    )
    return script_environment().get_template(SCRIPT_TEMPLATE).render(**values)


@dataclass(frozen=True)
class MusenInput:
    """The texts of a MUSEN folder and the numbers they were made from.

    ``meta`` holds the test geometry's ``meta`` (time step, heights, rotation, ...) under
    ``deck`` (as a LAMMPS run's record names it) and the job's times under ``musen`` (SI
    units); ``geometry`` is that geometry.
    """

    scene: str
    script: str
    bondmap: str
    meta: dict[str, Any]
    geometry: CompressionGeometry

    def write(self, folder: Path) -> None:
        folder = Path(folder)
        write_text_atomic(folder / SCENE_NAME, self.scene)
        write_text_atomic(folder / SCRIPT_NAME, self.script)
        write_text_atomic(folder / BONDMAP_NAME, self.bondmap)

    def publish(self, out_dir: Path) -> None:
        """Write the MUSEN folder ``out_dir``, built beside it and renamed into place (all
        or nothing)."""
        stage = new_stage(out_dir)
        try:
            self.write(stage)
            publish(stage, out_dir)
        finally:
            shutil.rmtree(stage, ignore_errors=True)


def render_musen(
    agg: Agglomerate,
    settings: SimulationSettings = SimulationSettings(),
    direction: Any = (0.0, 0.0, 1.0),
    *,
    saving_step: float = DEFAULT_SAVING_STEP,
    folder: str = ".",
) -> MusenInput:
    """Scene, script and bond map for compressing ``agg`` along ``direction`` in MUSEN.

    The agglomerate is rotated as for every engine (``direction`` -> +z); the platens,
    time step and length of the run are the test's (:func:`compression_geometry`).
    ``folder`` is how the script names the folder of its files (default ``.``: CMUSEN runs
    in that folder).
    """
    g = compression_geometry(agg, settings, direction)
    meta = g.meta()
    timing = musen_timing(meta, settings.compression, saving_step)
    scene = scene_text(agg, settings, g.positions, g.z_bottom, g.z_top)
    script = script_text(timing, settings.compression.speed, folder)
    return MusenInput(scene=scene, script=script, bondmap=bondmap_text(agg),
                      meta={"deck": meta, "musen": timing.to_dict()}, geometry=g)


def export_musen(
    agglomerate_dir: str | Path,
    out_dir: str | Path,
    settings: SimulationSettings = SimulationSettings(),
    direction: Any = (0.0, 0.0, 1.0),
    *,
    saving_step: float = DEFAULT_SAVING_STEP,
) -> MusenInput:
    """Write scene.txt, script.txt and bondmap.csv for the agglomerate folder into
    ``out_dir`` (built beside it and renamed into place: all or nothing)."""
    out_dir = Path(out_dir)
    check_replaceable(out_dir, MUSEN_FILES)
    musen = render_musen(read_agglomerate(agglomerate_dir), settings, direction, saving_step=saving_step)
    musen.publish(out_dir)
    return musen
