"""Render the LAMMPS decks (Jinja templates) and their data file: the engine's *write*.

The split follows ASE's calculators: this module only writes the input; the driver
(``wrapper.run.lammps.driver``) executes it, ``wrapper.run.outputs`` reads what LAMMPS
wrote. Where and when a test happens comes from ``wrapper.deck.geometry``, the same for
every engine; this module adds what is LAMMPS's: the contact and bond model's commands
(``templates/model.lmp.j2``), the neighbour lists and the deck's own loop.

A template is a sequence of named blocks: ``setup`` (everything before the run loop),
``loop`` (the deck's own loop of ``run`` commands, for plain ``lmp``), ``final`` (after it)
and, inside the loop, ``check`` (the commands after each chunk, the impact's stop rule).
A :class:`Deck` holds them as its parts: the file written to the run folder is
``setup + loop + final`` (``lmp -in`` runs it), and the driver issues ``setup``, then the
chunks and ``check`` itself, then ``final``, from the data alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jinja2
import numpy as np

from wrapper.deck.geometry import (
    CompressionGeometry,
    Geometry,
    ImpactGeometry,
    agglomerate_bonds,
    compression_geometry,
    impact_geometry,
)
from wrapper.deck.physics import effective_wall_modulus, hertz_estar, mindlin_gstar, sphere_mass
from wrapper.deck.settings import SimulationSettings
from wrapper.microstructure.agglomerate import Agglomerate
from wrapper.run.datafile import DATA_NAME, agglomerate_data, large_radius
from wrapper.run.templating import environment

DECK_NAME = "in.compress"
IMPACT_DECK = "in.impact"
TEMPLATE = "compress.lmp.j2"
IMPACT_TEMPLATE = "impact.lmp.j2"
#: The blocks of a deck template, in the order the deck file holds them.
PARTS = ("setup", "loop", "final")


def render_blocks(template: jinja2.Template, values: dict[str, Any]) -> dict[str, str]:
    """The named blocks of ``template`` rendered with ``values``: the whole template is
    rendered once (so that the blocks see its imports and macros) and each block's text
    recorded as it is rendered. The template's text must be the blocks of :data:`PARTS`
    one after the other (a template with text between them is refused: the deck file
    would not be its parts)."""
    context = template.new_context(values)
    recorded: dict[str, str] = {}
    for name, stack in context.blocks.items():
        def recording(ctx: Any, _render: Any = stack[0], _name: str = name) -> Any:
            pieces = []
            for piece in _render(ctx):
                pieces.append(piece)
                yield piece
            recorded[_name] = "".join(pieces)
        stack[0] = recording
    whole = "".join(template.root_render_func(context))
    blocks = {name: recorded[name] if name in recorded else "".join(render(context))
              for name, render in template.blocks.items()}
    if "".join(blocks.get(part, "") for part in PARTS) != whole:
        raise ValueError(f"template {template.name} holds text outside its blocks {', '.join(PARTS)}")
    return blocks


@dataclass(frozen=True)
class Deck:
    """A rendered test: the deck's parts, the data file and the numbers they were made from.

    ``setup``, ``loop`` and ``final`` are the deck file's parts in order; ``check`` the
    commands the loop issues after each of its ``n_chunks`` chunks of ``chunk`` steps
    (``""``: none). ``meta`` holds the resolved numbers (SI units) that ``run.json``
    records: time step and its limits, steps, sampling, positions of the platens or the
    target, rotation. ``plugin``: the deck loads the compiled MUSEN models.
    """

    name: str
    setup: str
    loop: str
    final: str
    check: str
    chunk: int
    n_chunks: int
    data: str
    meta: dict[str, Any]
    plugin: bool = False

    @property
    def text(self) -> str:
        """The deck file: its parts one after the other."""
        return self.setup + self.loop + self.final

    def write(self, folder: Path) -> None:
        """The deck, the data file and what they need beside them (the compiled MUSEN
        models, built now if the cache lacks them)."""
        if self.plugin:
            from wrapper.run.lammps.plugin_build import install_plugin

            install_plugin(Path(folder))
        (Path(folder) / self.name).write_text(self.text, encoding="utf-8")
        (Path(folder) / DATA_NAME).write_text(self.data, encoding="utf-8")


def neighbour_settings(agg: Agglomerate) -> tuple[float, float]:
    """(neighbour skin [m], communication cutoff [m]) of a deck: the skin 0.6 of the
    smallest radius, the cutoff the longest bond's 1.5 (or two largest radii) plus the skin."""
    radii = agg.radii
    r_small, r_max = float(radii.min()), float(radii.max())
    # The skin only sets how often the neighbour lists are rebuilt (check yes: whenever a
    # sphere moved half of it), not the physics. Spheres knocked loose fly off at 10-20 m/s
    # and force a rebuild every few dozen steps; 0.6 r_small was the fastest of 0.2-0.8
    # (a rebuild costs more than the longer lists: 1.04x over 0.2 on a 4 mm compression).
    skin = 0.6 * r_small
    max_bond = float(agg.bond_lengths.max()) if len(agg.bond_lengths) else 2 * r_max
    return skin, max(2.0 * r_max, 1.5 * max_bond) + skin


def model_values(agg: Agglomerate, settings: SimulationSettings, timestep: float) -> dict[str, Any]:
    """The values of the contact and bond model (``templates/model.lmp.j2``) that every
    deck renders; ``timestep`` [s]."""
    part, binder, contact = settings.particles, settings.binder, settings.contact
    radii = agg.radii
    r_small, r_max = float(radii.min()), float(radii.max())
    # Rolling spring damping: a fraction of critical for the smallest sphere's rolling mode,
    # whose effective mass is I / R*^2 = 0.4 m r^2 / (r/2)^2 = 1.6 m for equal spheres.
    m_small = part.density * 4.0 / 3.0 * math.pi * r_small**3
    rolling_damping = 2.0 * contact.rolling_damping_ratio * math.sqrt(contact.rolling_stiffness * 1.6 * m_small)

    musen_bond = binder.bond_model == "musen/elastic"
    # Spin drag gamma = c I / dt per atom type (1: r_large, 2: the others), as a base value
    # for type 2 and a scale for type 1 (fix viscous/sphere's own form).
    # (A general model: type 1 the largest radius, its inertia the scale of the others'.)
    r_large = large_radius(agg)
    fallback = agg.parameters.r_small if agg.parameters is not None else 0.5 * r_max
    r_other = float(radii[radii != r_large].min()) if np.any(radii != r_large) else fallback
    inertia = [0.4 * float(sphere_mass(r, part.density)) * r**2 for r in (r_large, r_other)]
    spin_gamma = contact.spin_drag * inertia[1] / timestep

    plugin_rolling = contact.rolling_model == "musen/rolling"
    if musen_bond:
        # MUSEN's bond: E G D L0 sigma tau per bond (the compiled bond_style musen/elastic).
        rows = np.column_stack([
            np.full(len(agg.bonds), binder.youngs_modulus), np.full(len(agg.bonds), binder.shear_modulus),
            2.0 * np.asarray(agg.bond_radii, dtype=float), np.asarray(agg.bond_lengths, dtype=float),
            np.full(len(agg.bonds), binder.normal_strength), np.full(len(agg.bonds), binder.tangential_strength),
        ]).reshape(-1, 6)
    else:
        rows = agglomerate_bonds(agg, settings).rows()  # bpm/rotational: Kr Ks Kt Kb Fcr Fcs Tct Tcb gn gs gr gt
    wall = (settings.wall.youngs_modulus, settings.wall.poisson_ratio)
    wall_estar = hertz_estar(part.youngs_modulus, part.poisson_ratio, *wall)
    pair_estar = hertz_estar(part.youngs_modulus, part.poisson_ratio, part.youngs_modulus, part.poisson_ratio)
    musen_contact = contact.model == "musen/hertz-mindlin"

    return dict(
        particle_E=part.youngs_modulus,
        particle_nu=part.poisson_ratio,
        restitution=contact.restitution,
        friction=contact.friction,
        tangential_damping=contact.tangential_damping,
        twisting=contact.twisting_model == "marshall",
        rolling_stiffness=contact.rolling_stiffness,
        rolling_damping=rolling_damping,
        # MUSEN's rolling model replaces LAMMPS's: no relative rolling resistance then.
        rolling_friction=0.0 if plugin_rolling else 2.0 * contact.rolling_friction,
        plugin_rolling=plugin_rolling,
        # LAMMPS's rolling spring only where it acts (the compiled rolling replaces it).
        rolling_spring=not plugin_rolling,
        rolling_mu=contact.rolling_friction,
        rolling_cap=contact.rolling_cap,
        pair_estar=pair_estar,
        wall_estar=wall_estar,
        musen_contact=musen_contact,
        pair_gstar=mindlin_gstar(part.youngs_modulus, part.poisson_ratio, part.youngs_modulus, part.poisson_ratio),
        wall_gstar=mindlin_gstar(part.youngs_modulus, part.poisson_ratio, *wall),
        musen_bond=musen_bond,
        plugin=musen_bond or plugin_rolling or musen_contact,
        wall_E=effective_wall_modulus(part, settings.wall),
        spin_gamma=spin_gamma,
        spin_scale_large=inertia[0] / inertia[1],
        spin_drag=contact.spin_drag,
        bond_rows=[tuple(float(v) for v in row) for row in rows],
    )


def _render(name: str, template: str, agg: Agglomerate, settings: SimulationSettings, g: Geometry,
            test_values: dict[str, Any], meta: dict[str, Any], data: str,
            resume_slot: int | None = None) -> Deck:
    """A deck from the test's geometry ``g`` and its own values (what every test shares:
    the model, the spheres and bonds, neighbours, time step, sampling, the loop).

    ``resume_slot`` (1 or 2): the deck continued from that checkpoint's restart file (its
    setup reads the restart file instead of the data file and appends to the raw files;
    ``wrapper.run.lammps.checkpoint``)."""
    skin, comm_cutoff = neighbour_settings(agg)
    model = model_values(agg, settings, g.timestep)
    values = dict(
        **model,
        **test_values,
        n_atoms=g.n_atoms,
        n_bonds=g.n_bonds,
        direction=g.direction,
        comm_cutoff=comm_cutoff,
        skin=skin,
        timestep=g.timestep,
        sample_every=g.sample_every,
        dump_every=settings.compression.dump_every,
        thermo_every=max(1, (g.steps // 50 // g.sample_every) * g.sample_every),
        chunk=g.chunk,
        n_chunks=g.n_chunks,
        resume=resume_slot is not None,
        restart_slot=0 if resume_slot is None else int(resume_slot),
    )
    blocks = render_blocks(environment().get_template(template), values)
    meta = {**meta, "bond_model": settings.binder.bond_model, "breakage_rule": settings.binder.breakage_rule,
            "rolling_model": settings.contact.rolling_model,
            "spin_drag_gamma_small": model["spin_gamma"]}  # N m s, type 2
    return Deck(name=name, setup=blocks["setup"], loop=blocks["loop"], final=blocks.get("final", ""),
                check=blocks.get("check", ""), chunk=g.chunk, n_chunks=g.n_chunks, data=data, meta=meta,
                plugin=model["plugin"])


def render_deck(
    agg: Agglomerate,
    settings: SimulationSettings = SimulationSettings(),
    direction: Any = (0.0, 0.0, 1.0),
    *,
    velocities: np.ndarray | None = None,
    angular_velocities: np.ndarray | None = None,
    steps: int | None = None,
    sample_every: int | None = None,
    resume_slot: int | None = None,
) -> Deck:
    """The compression deck and data file for compressing ``agg`` along ``direction``.

    The agglomerate is rotated so that the unit vector ``direction`` (in its own frame)
    becomes +z; the platens are perpendicular to z, the lower one touching the lowest
    sphere, the upper one the highest (or ``platen_gap`` away). ``velocities`` and
    ``angular_velocities`` (n, 3), in the agglomerate's frame, start the spheres moving;
    ``steps`` and ``sample_every`` fix the run length and sampling instead of deriving
    them from the deformation (the validation cases use these). ``resume_slot``: as
    :func:`_render`.
    """
    g: CompressionGeometry = compression_geometry(agg, settings, direction, steps=steps, sample_every=sample_every)
    values = dict(speed=g.speed, z_bottom=g.z_bottom, z_top=g.z_top, height=g.height, steps=g.steps,
                  travel=g.travel, platen_gap=g.platen_gap, max_deformation=g.max_deformation)
    rotate = (lambda a: None if a is None else np.asarray(a, dtype=float) @ g.rotation.T)
    data = agglomerate_data(agg, g.positions, settings.particles.density, g.z_bottom, g.z_top,
                            rotate(velocities), rotate(angular_velocities))
    return _render(DECK_NAME, TEMPLATE, agg, settings, g, values, g.meta(), data, resume_slot)


def render_impact(agg: Agglomerate, settings: SimulationSettings = SimulationSettings(),
                  direction: Any = (0.0, 0.0, -1.0), *, resume_slot: int | None = None) -> Deck:
    """The impact deck and data file: ``agg`` with ``direction`` (its own frame) pointing
    at the target, every sphere at the impact velocity (``resume_slot``: as
    :func:`_render`)."""
    g: ImpactGeometry = impact_geometry(agg, settings, direction)
    imp = settings.impact
    values = dict(velocity=g.velocity, angle=g.angle, gravity=g.gravity, target_gap=imp.target_gap,
                  z_target=g.z_target, settle_steps=g.settle_steps, settle_time=imp.settle_time,
                  max_time=imp.max_time)
    velocities = np.tile(np.array(g.velocity_vector), (g.n_atoms, 1))
    data = agglomerate_data(agg, g.positions, settings.particles.density, g.z_target, g.z_high, velocities)
    return _render(IMPACT_DECK, IMPACT_TEMPLATE, agg, settings, g, values, g.meta(), data, resume_slot)
