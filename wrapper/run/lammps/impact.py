"""The impact test in LAMMPS: an agglomerate thrown at a fixed plane target.

``render_impact`` writes the deck (``templates/impact.lmp.j2``, the contact and bond model
of the compression deck) and the data file; ``execute_impact`` runs it in chunks with the
deck's own stop rule; ``impact_lammps(AGGDIR, RUNDIR, settings, direction)`` does both
and leaves the run folder: ``in.impact``, ``agglomerate.data``, ``impact.txt`` and
``impact.csv`` (time [s], force_target [N], target_contacts, kinetic_energy [J],
rotational_energy [J], bonds_intact), ``broken_bonds.txt`` / ``broken_bonds.csv`` (as a
compression's), ``energy.txt`` / ``energy.csv`` (the energy budget, ``wrapper.run.energy``),
``final.dump`` / ``final_state.csv`` (every sphere's position [m], velocity [m/s] and
angular velocity [rad/s] at the end) and ``run.json`` (with ``stop_reason``: ``settled`` or
``max_time``).

The agglomerate is rotated so that the chosen direction (in its own frame) points at the
target (-z); it starts ``target_gap`` above it, every sphere at the impact velocity, at
``angle`` from the normal in the x-z plane, without spin. SI units.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wrapper import __version__
from wrapper.identity import code_identity
from wrapper.deck.physics import rotation_to_z, sphere_mass
from wrapper.deck.settings import SimulationSettings, unit_direction
from wrapper.errors import ParameterError
from wrapper.fileio import check_replaceable, fmt, write_text_atomic
from wrapper.microstructure.agglomerate import Agglomerate
from wrapper.microstructure.io import read_agglomerate
from wrapper.run.folder import RUN_JSON, agglomerate_record, build_run_folder
from wrapper.run.lammps.deck import (  # (SAMPLES_PER_CHUNK: the stop rule is checked between chunks)
    DATA_NAME,
    MIN_STEPS,
    SAMPLES_PER_CHUNK,
    check_timestep,
    data_file,
    environment,
    hertz_estar,
    large_radius,
    model_values,
    neighbour_geometry,
    setup_part,
    step_limits,
)
from wrapper.run.lammps.driver import LOG_NAME, LammpsError, _Progress, lammps_session
from wrapper.run.lammps.plugin_build import PLUGIN_NAME, install_plugin, plugin_library
from wrapper.run.energy import ENERGY_CSV, ENERGY_PNG, ENERGY_RAW, write_energy_csv
from wrapper.run.outputs import BROKEN_CSV, BROKEN_RAW, read_broken_raw, region_names, write_broken_csv

IMPACT_DECK = "in.impact"
IMPACT_TEMPLATE = "impact.lmp.j2"
IMPACT_RAW = "impact.txt"
IMPACT_CSV = "impact.csv"
FINAL_DUMP = "final.dump"
FINAL_CSV = "final_state.csv"
IMPACT_COLUMNS = ("time", "force_target", "target_contacts", "kinetic_energy", "rotational_energy", "bonds_intact")
FINAL_COLUMNS = ("id", "radius", "mass", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz")
#: Every file an impact run folder may hold.
IMPACT_FILES = {IMPACT_DECK, DATA_NAME, LOG_NAME, RUN_JSON, IMPACT_RAW, IMPACT_CSV, BROKEN_RAW, BROKEN_CSV,
                FINAL_DUMP, FINAL_CSV, PLUGIN_NAME, "spheres.dump", "fragments.json", "fragments.png", "result.json",
                ENERGY_RAW, ENERGY_CSV, ENERGY_PNG}
CHECK_START, CHECK_END, FINAL_MARKER = "# --- check ---", "# --- end check ---", "# --- final ---"


class ImpactError(LammpsError):
    """LAMMPS stopped with an error during an impact run."""


def hertz_contact_time(mass: float, radius: float, estar: float, velocity: float) -> float:
    """Duration [s] of an elastic Hertz impact of a sphere on a rigid-mass plane:
    2.87 (m^2 / (R E*^2 v))^(1/5) (Johnson, Contact Mechanics, 11.4)."""
    return 2.87 * (mass**2 / (radius * estar**2 * velocity)) ** 0.2


@dataclass(frozen=True)
class ImpactDeck:
    """A rendered impact: the deck, the data file and the numbers they were made from."""

    text: str
    data: str
    meta: dict[str, Any]
    plugin: bool = False

    @property
    def setup_text(self) -> str:
        return setup_part(self.text)

    @property
    def check_text(self) -> str:
        """The stop rule's commands, issued after every chunk."""
        return self.text.split(CHECK_START, 1)[1].split(CHECK_END, 1)[0].strip("\n") + "\n"

    @property
    def final_text(self) -> str:
        return self.text.split(FINAL_MARKER, 1)[1].strip("\n") + "\n"

    def write(self, folder: Path) -> None:
        if self.plugin:
            install_plugin(Path(folder))
        (Path(folder) / IMPACT_DECK).write_text(self.text, encoding="utf-8")
        (Path(folder) / DATA_NAME).write_text(self.data, encoding="utf-8")


def render_impact(agg: Agglomerate, settings: SimulationSettings = SimulationSettings(),
                  direction: Any = (0.0, 0.0, -1.0)) -> ImpactDeck:
    """Render the impact of ``agg`` with ``direction`` (its own frame) pointing at the target."""
    d = unit_direction(direction)
    imp, part, binder = settings.impact, settings.particles, settings.binder
    # The direction becomes -z (towards the target below).
    rotation = rotation_to_z(tuple(-c for c in d))
    positions = agg.positions @ rotation.T
    radii = agg.radii
    z_low = float(np.min(positions[:, 2] - radii))
    z_high = float(np.max(positions[:, 2] + radii))
    z_target = z_low - imp.target_gap

    coeffs, dt_rayleigh, dt_bonds = step_limits(agg, settings)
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
    n_chunks = max(1, int(math.ceil(imp.max_time / (chunk * timestep))))
    settle_steps = int(math.ceil(imp.settle_time / timestep))

    skin, comm_cutoff, box = neighbour_geometry(agg, positions, z_target, z_high)

    model = model_values(agg, settings, timestep, coeffs)
    angle = math.radians(imp.angle)
    v = imp.velocity * np.array([math.sin(angle), 0.0, -math.cos(angle)])
    velocities = np.tile(v, (len(radii), 1))
    values = dict(
        **model,
        n_atoms=len(radii),
        n_bonds=len(agg.bonds),
        direction=d,
        velocity=imp.velocity,
        angle=imp.angle,
        gravity=imp.gravity,
        comm_cutoff=comm_cutoff,
        skin=skin,
        timestep=timestep,
        target_gap=imp.target_gap,
        z_target=z_target,
        sample_every=sample_every,
        dump_every=settings.compression.dump_every,
        thermo_every=max(1, (n_chunks * chunk // 50 // sample_every) * sample_every),
        chunk=chunk,
        n_chunks=n_chunks,
        settle_steps=settle_steps,
        settle_time=imp.settle_time,
        max_time=imp.max_time,
    )
    text = environment().get_template(IMPACT_TEMPLATE).render(**values)
    data = data_file(positions, radii, agg.bonds, part.density, large_radius(agg), box, velocities, None)
    mass = sphere_mass(radii, part.density)
    meta = {
        "direction": list(d),
        "rotation": rotation.tolist(),
        "velocity": imp.velocity,
        "angle": imp.angle,
        "velocity_vector": v.tolist(),
        "mass_specific_energy": 0.5 * imp.velocity**2,  # J/kg
        "mass": float(np.sum(mass)),
        "kinetic_energy": float(0.5 * np.sum(mass) * imp.velocity**2),
        "timestep": timestep,
        "timestep_auto": dt_auto,
        "timestep_rayleigh": dt_rayleigh,
        "timestep_bonds": dt_bonds,
        "contact_time_smallest": contact_time,
        "sample_every": sample_every,
        "chunk": chunk,
        "n_chunks": n_chunks,
        "max_steps": n_chunks * chunk,
        "settle_steps": settle_steps,
        "z_target": z_target,
        "height": z_high - z_low,
        "n_atoms": len(radii),
        "n_bonds": len(agg.bonds),
        "bond_model": binder.bond_model,
        "rolling_model": settings.contact.rolling_model,
        "gravity": imp.gravity,
    }
    return ImpactDeck(text=text, data=data, meta=meta, plugin=model["plugin"])


@dataclass(frozen=True)
class ImpactOutcome:
    steps_done: int
    stop_reason: str  # "settled" or "max_time"
    wall_time: float  # s
    lammps_version: int


def execute_impact(folder: Path, deck: ImpactDeck, progress: bool | str | None = None) -> ImpactOutcome:
    """Run the impact deck in ``folder``: its chunks and, after each, its stop rule."""
    folder = Path(folder)
    meta = deck.meta
    t0 = time.perf_counter()
    with lammps_session(folder, ImpactError) as lmp:
        version = lmp.version()
        lmp.commands_string(deck.setup_text)
        bar = _Progress(meta["n_chunks"] * meta["chunk"] * meta["timestep"], progress, True, label="impact",
                        desc="simulated", unit="us", scale=1e6)
        done, settled = 0, False
        while done < meta["n_chunks"] * meta["chunk"]:
            lmp.command(f"run {meta['chunk']} post no" if done == 0 else f"run {meta['chunk']} pre no post no")
            done += meta["chunk"]
            lmp.commands_string(deck.check_text)
            bar.update(done * meta["timestep"])
            settled = lmp.extract_variable("settled") > 0.5
            if settled:
                break
        bar.close()
        lmp.commands_string(deck.final_text)
    return ImpactOutcome(steps_done=done, stop_reason="settled" if settled else "max_time",
                         wall_time=time.perf_counter() - t0, lammps_version=int(version))


def write_impact_csvs(folder: Path, timestep: float, regions=None) -> None:
    """impact.txt -> impact.csv, broken_bonds.txt -> broken_bonds.csv (``regions``: the
    region of every sphere, for its region columns), final.dump -> final_state.csv (ids of
    particles.csv: atom id - 1)."""
    folder = Path(folder)
    rows = np.loadtxt(folder / IMPACT_RAW, comments="#", ndmin=2)
    lines = [",".join(IMPACT_COLUMNS)]
    for r in rows:
        lines.append(f"{fmt(float(r[1]))},{fmt(float(r[2]))},{int(round(r[3]))},{fmt(float(r[4]))},"
                     f"{fmt(float(r[5]))},{int(round(r[6]))}")
    write_text_atomic(folder / IMPACT_CSV, "\n".join(lines) + "\n")
    write_broken_csv(folder, read_broken_raw(folder, timestep, regions))
    write_energy_csv(folder, "impact")
    dump = (folder / FINAL_DUMP).read_text().splitlines()
    start = next(k for k, line in enumerate(dump) if line.startswith("ITEM: ATOMS")) + 1
    state = np.array([[float(v) for v in line.split()] for line in dump[start:]])
    state = state[np.argsort(state[:, 0])]
    lines = [",".join(FINAL_COLUMNS)]
    for r in state:
        # id type radius mass x y z vx vy vz wx wy wz -> without the type, ids from 0
        lines.append(",".join([str(int(r[0]) - 1)] + [fmt(float(v)) for v in r[2:]]))
    write_text_atomic(folder / FINAL_CSV, "\n".join(lines) + "\n")


def impact_lammps(agglomerate_dir: str | Path, out_dir: str | Path,
                  settings: SimulationSettings = SimulationSettings(), direction: Any = (0.0, 0.0, -1.0), *,
                  progress: bool | str | None = None) -> dict[str, Any]:
    """Throw the agglomerate of ``agglomerate_dir`` at the target; write the run folder.

    Returns the record written to ``run.json``. Bad input raises
    :class:`~wrapper.errors.ParameterError` or :class:`~wrapper.errors.DataError` before
    anything is written; a run LAMMPS aborts is published with ``status: failed`` and
    raises :class:`ImpactError`.
    """
    out_dir = Path(out_dir)
    check_replaceable(out_dir, IMPACT_FILES)
    agglomerate_dir = Path(agglomerate_dir)
    agg = read_agglomerate(agglomerate_dir)
    deck = render_impact(agg, settings, direction)
    if deck.plugin:
        plugin_library()  # build (or find) the compiled MUSEN models before writing anything
    record: dict[str, Any] = {
        "status": "running",
        "test": "impact",
        "agglomerate": agglomerate_record(agg, agglomerate_dir),
        "settings": settings.to_dict(),
        "deck": deck.meta,
        "coreshell_version": __version__,
        "model": code_identity(),  # which code made it (wrapper.identity)
        "units": "SI (m, s, N, J)",
    }

    def run(stage: Path) -> dict[str, Any]:
        outcome = execute_impact(stage, deck, progress)
        write_impact_csvs(stage, deck.meta["timestep"], region_names(agg))
        return dict(steps_done=outcome.steps_done, stop_reason=outcome.stop_reason,
                    simulated_time=outcome.steps_done * deck.meta["timestep"], wall_time=outcome.wall_time,
                    lammps_version=outcome.lammps_version)

    return build_run_folder(out_dir, record, deck.write, run)
