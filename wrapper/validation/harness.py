"""Run one small case both in LAMMPS (through the project's own deck and driver) and in
the independent reference integrator (``reference/``), from the same agglomerate files
and the same settings."""

from __future__ import annotations

import dataclasses
import math
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import reference
from wrapper.deck.settings import SimulationSettings
from wrapper.microstructure.agglomerate import CORE, Agglomerate
from wrapper.microstructure.bonds import bond_volume
from wrapper.microstructure.io import write_agglomerate
from wrapper.microstructure.parameters import AgglomerateParameters, PackingSettings
from wrapper.run.lammps.deck import render_deck, render_impact
from wrapper.run.lammps.driver import execute
from wrapper.run.lammps.engine import ImpactError, compression_plan, impact_plan
from wrapper.run.outputs import IMPACT_RAW, read_broken_raw, read_force_raw


def hand_made(positions, radii, bonds=(), bond_radius_ratio: float = 0.4) -> Agglomerate:
    """An agglomerate of a few spheres placed by hand (SI units)."""
    positions = np.asarray(positions, dtype=float)
    radii = np.asarray(radii, dtype=float)
    bonds = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
    i, j = bonds.T
    lengths = np.linalg.norm(positions[i] - positions[j], axis=1)
    bond_radii = bond_radius_ratio * np.minimum(radii[i], radii[j])
    r_large = float(radii.max())
    r_small = float(radii.min()) if radii.min() < r_large else 0.5 * r_large
    extent = float(np.max(np.linalg.norm(positions, axis=1) + radii))
    params = AgglomerateParameters(radius=max(extent * 1.01, 2.01 * r_large), r_large=r_large, r_small=r_small,
                                   core_mixing=0.7)
    return Agglomerate(
        positions=positions, radii=radii, region=np.full(len(radii), CORE, np.int8), bonds=bonds,
        bond_radii=bond_radii, bond_lengths=lengths, bond_volumes=bond_volume(lengths, radii[i], radii[j], bond_radii),
        parameters=params, packing=PackingSettings(), core_radius=params.resolved_core_radius(), threshold=None, seed=0,
    )


@dataclass
class Frames:
    """Per-atom arrays of dump frames (ids in agglomerate order): x, v, omega, f, torque."""

    step: np.ndarray
    x: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    f: np.ndarray
    torque: np.ndarray


def read_dump(path: Path, n: int) -> Frames:
    lines = path.read_text().splitlines()
    steps, rows = [], []
    k = 0
    while k < len(lines):
        if lines[k] == "ITEM: TIMESTEP":
            steps.append(int(lines[k + 1]))
            body = np.array([[float(v) for v in line.split()] for line in lines[k + 9:k + 9 + n]])
            rows.append(body[np.argsort(body[:, 0])])
            k += 9 + n
        else:
            k += 1
    data = np.array(rows)
    return Frames(np.array(steps), data[:, :, 3:6], data[:, :, 6:9], data[:, :, 9:12], data[:, :, 12:15],
                  data[:, :, 15:18])


def reference_models(settings: SimulationSettings, ref_agg) -> tuple:
    """The reference's contact models, bond coefficients and Simulation keywords (breakage
    rule, spin drag, bond and rolling model) for the project's ``settings``: the compiled
    MUSEN models (the default profile) against the reference's own, or LAMMPS's stock ones."""
    sim_settings = settings.to_dict()
    musen_contact = settings.contact.model == "musen/hertz-mindlin"
    musen_bond = settings.binder.bond_model == "musen/elastic"
    musen_rolling = settings.contact.rolling_model == "musen/rolling" and not musen_contact
    if musen_contact:  # MUSEN's Hertz-Mindlin with its rolling resistance inside
        pair, wall = reference.musen_interactions(sim_settings)
    else:
        pair, wall = reference.contact_models(sim_settings, float(ref_agg.radii.min()))
    if musen_rolling:  # MUSEN's torque replaces the rolling spring
        pair, wall = (dataclasses.replace(model, mu_roll=0.0) for model in (pair, wall))
    if musen_bond:
        coeffs = reference.musen_bond_coefficients(ref_agg.bond_radii, ref_agg.bond_lengths, sim_settings)
    else:
        coeffs = reference.bond_coefficients(ref_agg.radii, ref_agg.bonds, ref_agg.bond_radii, ref_agg.bond_lengths,
                                             sim_settings)
    models = dict(breakage_rule=reference.breakage_rule(sim_settings), spin_drag=reference.spin_drag(sim_settings),
                  bond_model="musen" if musen_bond else "bpm/rotational")
    if musen_contact:
        models["contact"] = "musen"
    else:
        models.update(rolling="musen" if musen_rolling else "sds",
                      rolling_friction=settings.contact.rolling_friction if musen_rolling else 0.0)
    return pair, wall, coeffs, models


@dataclass
class Both:
    """A case run in both codes."""

    lammps_samples: np.ndarray  # rows: step time displacement deformation force_top force_bottom bonds
    lammps_broken: list[tuple[int, int, int]]
    lammps_frames: Frames | None
    reference_samples: np.ndarray  # rows: step time displacement force_top force_bottom bonds
    reference_broken: list[tuple[int, int, int]]
    reference_frames: Frames | None
    meta: dict
    simulation: reference.Simulation = field(repr=False, default=None)
    quaternions: np.ndarray | None = None  # the reference's orientations at its frames


def run_both(
    agg: Agglomerate,
    settings: SimulationSettings,
    *,
    steps: int,
    sample_every: int = 1,
    dump_every: int = 0,
    velocities=None,
    angular_velocities=None,
    reference_bonds: reference.BondCoefficients | None = None,
) -> Both:
    """Run ``agg`` for ``steps`` steps in LAMMPS and in the reference, sampling alike."""
    settings = settings.replace("compression", dump_every=dump_every)
    work = Path(tempfile.mkdtemp(prefix="coreshell-validate."))
    try:
        deck = render_deck(agg, settings, (0.0, 0.0, 1.0), velocities=velocities,
                           angular_velocities=angular_velocities, steps=steps, sample_every=sample_every)
        run_dir = work / "run"
        run_dir.mkdir()
        deck.write(run_dir)
        m = deck.meta
        plan = dataclasses.replace(compression_plan(deck, settings.compression), early_stop_margin=None)
        execute(run_dir, deck.setup, plan, progress=False)
        curve = read_force_raw(run_dir)
        lammps = np.stack([curve.step, curve.time, curve.displacement, curve.deformation, curve.force_top,
                           curve.force_bottom, curve.bonds_intact], axis=1)
        broken = read_broken_raw(run_dir, m["timestep"])
        lammps_broken = sorted(zip(broken.step.tolist(), broken.i.tolist(), broken.j.tolist()))
        frames = read_dump(run_dir / "spheres.dump", agg.n_particles) if dump_every else None

        # The reference reads the same agglomerate files and the same settings.
        write_agglomerate(agg, work / "agg")
        ref_agg = reference.read_agglomerate(work / "agg")
        sim_settings = settings.to_dict()
        pair, wall, coeffs, models = reference_models(settings, ref_agg)
        coeffs = reference_bonds or coeffs
        comp = sim_settings["compression"]
        z = ref_agg.positions[:, 2]
        gap = comp["platen_gap"]
        sim = reference.Simulation(
            ref_agg.positions, ref_agg.radii, ref_agg.bonds, coeffs, pair, wall, sim_settings["particles"]["density"],
            m["timestep"], float(np.min(z - ref_agg.radii)) - gap, float(np.max(z + ref_agg.radii)) + gap,
            comp["speed"], velocities=velocities, angular_velocities=angular_velocities,
            **models)
        captured = []

        def capture(s: reference.Simulation) -> None:
            if dump_every and s.step % dump_every == 0:
                captured.append((s.step, s.x.copy(), s.v.copy(), s.omega.copy(), s.f.copy(), s.torque.copy(),
                                 s.q.copy()))

        if dump_every:
            capture(sim)
        record = sim.run(m["steps"], sample_every=m["sample_every"], callback=capture)
        ref_frames, quats = None, None
        if captured:
            ref_frames = Frames(np.array([c[0] for c in captured]), *(np.array([c[k] for c in captured])
                                                                    for k in range(1, 6)))
            quats = np.array([c[6] for c in captured])
        return Both(lammps, lammps_broken, frames, record.array(), sorted(record.broken), ref_frames, m, sim, quats)
    finally:
        shutil.rmtree(work, ignore_errors=True)


@dataclass
class ImpactBoth:
    """An impact run in both codes: samples (step, time, target load, contacts) and frames."""

    lammps_samples: np.ndarray  # rows: step time force_target target_contacts kinetic rotational bonds
    lammps_frames: Frames
    reference_samples: np.ndarray  # rows: step time force on the target
    reference_frames: Frames
    lammps_broken: list[tuple[int, int, int]]
    reference_broken: list[tuple[int, int, int]]
    meta: dict


def run_impact_both(agg: Agglomerate, settings: SimulationSettings, *, dump_every: int = 1) -> ImpactBoth:
    """Throw ``agg`` (direction -z, as it lies) at the target in LAMMPS (the project's impact
    deck and driver) and in the reference, for as many steps as LAMMPS ran."""
    settings = settings.replace("compression", dump_every=dump_every)
    work = Path(tempfile.mkdtemp(prefix="coreshell-validate-impact."))
    try:
        deck = render_impact(agg, settings, (0.0, 0.0, -1.0))
        run_dir = work / "run"
        run_dir.mkdir()
        deck.write(run_dir)
        outcome = execute(run_dir, deck.setup, impact_plan(deck), progress=False, error=ImpactError)
        m = deck.meta
        lammps = np.loadtxt(run_dir / IMPACT_RAW, comments="#", ndmin=2)
        frames = read_dump(run_dir / "spheres.dump", agg.n_particles)
        broken = read_broken_raw(run_dir, m["timestep"])
        lammps_broken = sorted(zip(broken.step.tolist(), broken.i.tolist(), broken.j.tolist()))

        write_agglomerate(agg, work / "agg")
        ref_agg = reference.read_agglomerate(work / "agg")
        sim_settings = settings.to_dict()
        pair, wall, coeffs, models = reference_models(settings, ref_agg)
        velocities = np.tile(np.array(m["velocity_vector"]), (agg.n_particles, 1))
        sim = reference.Simulation(
            ref_agg.positions, ref_agg.radii, ref_agg.bonds, coeffs, pair, wall, sim_settings["particles"]["density"],
            m["timestep"], m["z_target"], 1.0, 0.0, velocities=velocities, **models)
        captured = []

        def capture(s: reference.Simulation) -> None:
            if s.step % dump_every == 0:
                captured.append((s.step, s.x.copy(), s.v.copy(), s.omega.copy(), s.f.copy(), s.torque.copy()))

        capture(sim)
        record = sim.run(outcome.steps_done, sample_every=m["sample_every"], callback=capture)
        samples = record.array()  # step time displacement force_top force_bottom bonds
        ref_frames = Frames(np.array([c[0] for c in captured]), *(np.array([c[k] for c in captured])
                                                                for k in range(1, 6)))
        return ImpactBoth(lammps, frames, samples[:, [0, 1, 4]], ref_frames, lammps_broken, sorted(record.broken), m)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def relative_error(value: float, target: float) -> float:
    if target == 0:
        return abs(value)
    return abs(value - target) / abs(target)


def hertz_contact_time(meff: float, kn: float, reff: float, speed: float) -> float:
    """Duration [s] of an elastic Hertz impact: 2 (delta_max / v) * int_0^1 dx / sqrt(1 - x^(5/2)).

    F = kn sqrt(R*) d^(3/2), delta_max = (5 m* v^2 / (4 kn sqrt(R*)))^(2/5).
    """
    from scipy.integrate import quad

    k = kn * math.sqrt(reff)
    delta_max = (5.0 * meff * speed**2 / (4.0 * k)) ** 0.4
    integral, _ = quad(lambda x: 1.0 / math.sqrt(1.0 - x**2.5), 0.0, 1.0, limit=200)
    return 2.0 * delta_max / speed * integral
