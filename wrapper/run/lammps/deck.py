"""Render the compression deck (Jinja template) and the LAMMPS data file.

The split follows ASE's calculators: this module only *writes the input*; running it is
``wrapper.run``, reading what LAMMPS wrote is ``wrapper.run.outputs`` and
``wrapper.analysis``. A :class:`Deck` is immutable and holds the exact texts written to
``in.compress`` and ``agglomerate.data``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import jinja2
import numpy as np

from wrapper.deck.physics import (
    bond_coefficients,
    bond_timestep,
    rayleigh_timestep,
    rotation_to_z,
    sphere_mass,
)
from wrapper.deck.settings import SimulationSettings, effective_wall_modulus, unit_direction
from wrapper.errors import ParameterError
from wrapper.fileio import fmt
from wrapper.microstructure.agglomerate import Agglomerate

DECK_NAME = "in.compress"
DATA_NAME = "agglomerate.data"
TEMPLATE = "compress.lmp.j2"


def _template_dir() -> Path:
    """The templates shipped with the package (``wrapper/templates`` once installed) or,
    in a checkout (an editable install), the top-level ``templates/`` folder."""
    package = Path(__file__).resolve().parents[2]  # wrapper/ (this file: wrapper/run/lammps/deck.py)
    for folder in (package / "templates", package.parent / "templates"):
        if (folder / TEMPLATE).is_file():
            return folder
    raise FileNotFoundError(f"the deck templates are missing: neither {package / 'templates'} nor "
                            f"{package.parent / 'templates'} holds {TEMPLATE}")


def _num(value: Any) -> str:
    """Jinja filter: a finite real number as exact text; anything else is refused."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"only numbers may be rendered into a LAMMPS deck, got {value!r}")
    if not math.isfinite(value):
        raise TypeError(f"non-finite number {value!r} cannot be rendered into a LAMMPS deck")
    return fmt(value) if isinstance(value, (float, np.floating)) else str(int(value))


def _int(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"only integers may be rendered here, got {value!r}")
    return str(int(value))


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(_template_dir())),
        undefined=jinja2.StrictUndefined,
        autoescape=False,
        keep_trailing_newline=True,
    )
    env.filters["num"] = _num
    env.filters["int"] = _int
    return env


@dataclass(frozen=True)
class Deck:
    """A rendered compression: the deck, the data file and the numbers they were made from.

    ``meta`` holds the resolved numbers (SI units) that ``run.json`` records: time step and
    its limits, steps, sampling interval, platen positions, initial height, rotation.
    """

    text: str
    data: str
    meta: dict[str, Any]
    plugin: bool = False

    def write(self, folder: Path) -> None:
        """The deck, the data file and what they need beside them (the compiled MUSEN
        models, built now if the cache lacks them)."""
        if self.plugin:
            from wrapper.run.lammps.plugin_build import install_plugin

            install_plugin(Path(folder))
        (Path(folder) / DECK_NAME).write_text(self.text, encoding="utf-8")
        (Path(folder) / DATA_NAME).write_text(self.data, encoding="utf-8")

    @property
    def setup_text(self) -> str:
        """Everything before the run section (the driver issues its chunks itself)."""
        return setup_part(self.text)


#: The fewest time steps a run may have: fewer (a time step longer than the compression or
#: the impact's max_time) resolve nothing.
MIN_STEPS = 10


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


RUN_MARKER = "# --- run ---"
#: Steps of one chunk, in samples: progress and early-stop checks happen between chunks.
SAMPLES_PER_CHUNK = 10


def hertz_estar(e1: float, nu1: float, e2: float, nu2: float) -> float:
    """Effective modulus E* = ((1 - nu1^2)/E1 + (1 - nu2^2)/E2)^-1 [Pa] of a Hertz contact."""
    return 1.0 / ((1.0 - nu1**2) / e1 + (1.0 - nu2**2) / e2)


def mindlin_gstar(e1: float, nu1: float, e2: float, nu2: float) -> float:
    """MUSEN's effective shear modulus G* = ((2 - nu1)/G1 + (2 - nu2)/G2)^-1 [Pa],
    G = E/(2 (1 + nu)) (``CSimplifiedScene::CalculateInteractionProperty``)."""
    g1, g2 = e1 / (2.0 * (1.0 + nu1)), e2 / (2.0 * (1.0 + nu2))
    return 1.0 / ((2.0 - nu1) / g1 + (2.0 - nu2) / g2)


def setup_part(deck_text: str) -> str:
    """The part of a rendered deck before its run section."""
    head, sep, _ = deck_text.partition(RUN_MARKER)
    if not sep:
        raise ValueError("not a coreshell compression deck: no run section")
    return head


def data_file(positions: np.ndarray, radii: np.ndarray, bonds: np.ndarray, density: float,
              r_large: float, box: np.ndarray, velocities: np.ndarray | None = None,
              angular_velocities: np.ndarray | None = None) -> str:
    """LAMMPS data file (``atom_style bpm/sphere``): ``id mol type diameter density x y z``.

    Atom ids are particles.csv ids + 1; type 1 = large, 2 = small; bond k has type k.
    Initial velocities [m/s] and angular velocities [rad/s], if given, go to a
    ``Velocities`` section (``id vx vy vz wx wy wz``).
    """
    n, m = len(radii), len(bonds)
    lines = [
        "coreshell agglomerate (SI units)",
        "",
        f"{n} atoms",
        f"{m} bonds",
        "2 atom types",
        f"{m} bond types",
        "",
        f"{fmt(box[0, 0])} {fmt(box[0, 1])} xlo xhi",
        f"{fmt(box[1, 0])} {fmt(box[1, 1])} ylo yhi",
        f"{fmt(box[2, 0])} {fmt(box[2, 1])} zlo zhi",
        "",
        "Atoms # bpm/sphere",
        "",
    ]
    for k in range(n):
        kind = 1 if radii[k] == r_large else 2
        x, y, z = positions[k]
        lines.append(f"{k + 1} 1 {kind} {fmt(2 * radii[k])} {fmt(density)} {fmt(x)} {fmt(y)} {fmt(z)}")
    if velocities is not None or angular_velocities is not None:
        vel = np.zeros((n, 3)) if velocities is None else np.asarray(velocities, dtype=float)
        ang = np.zeros((n, 3)) if angular_velocities is None else np.asarray(angular_velocities, dtype=float)
        lines += ["", "Velocities", ""]
        lines += [f"{k + 1} " + " ".join(fmt(c) for c in (*vel[k], *ang[k])) for k in range(n)]
    if m:
        lines += ["", "Bonds", ""]
        lines += [f"{k + 1} {k + 1} {i + 1} {j + 1}" for k, (i, j) in enumerate(bonds)]
    return "\n".join(lines) + "\n"


def step_limits(agg: Agglomerate, settings: SimulationSettings):
    """(the bonds' beam mapping, the Rayleigh time step of the smallest sphere [s], the
    shortest bond oscillation time [s]): what a deck's automatic time step is made of."""
    radii = agg.radii
    i, j = agg.bonds.T if len(agg.bonds) else (np.empty(0, int), np.empty(0, int))
    coeffs = bond_coefficients(agg.bond_radii, agg.bond_lengths, radii[i], radii[j], settings.binder,
                               settings.particles)
    return coeffs, rayleigh_timestep(float(radii.min()), settings.particles), bond_timestep(coeffs)


def neighbour_geometry(agg: Agglomerate, positions: np.ndarray, z_low: float,
                       z_high: float) -> tuple[float, float, np.ndarray]:
    """(neighbour skin [m], communication cutoff [m], box [[lo, hi]] x 3 [m]) of a deck:
    the skin 0.6 of the smallest radius, the cutoff the longest bond's 1.5 (or two
    largest radii) plus the skin, the box the spheres' lateral reach and ``z_low``..
    ``z_high`` (platens or target) with two largest radii to spare (``boundary m``
    grows it as spheres move)."""
    radii = agg.radii
    r_small, r_max = float(radii.min()), float(radii.max())
    # The skin only sets how often the neighbour lists are rebuilt (check yes: whenever a
    # sphere moved half of it), not the physics. Spheres knocked loose fly off at 10-20 m/s
    # and force a rebuild every few dozen steps; 0.6 r_small was the fastest of 0.2-0.8
    # (a rebuild costs more than the longer lists: 1.04x over 0.2 on a 4 mm compression).
    skin = 0.6 * r_small
    max_bond = float(agg.bond_lengths.max()) if len(agg.bond_lengths) else 2 * r_max
    comm_cutoff = max(2.0 * r_max, 1.5 * max_bond) + skin
    reach = float(np.max(np.abs(positions[:, :2]) + radii[:, None])) + 2 * r_max
    box = np.array([[-reach, reach], [-reach, reach], [z_low - 2 * r_max, z_high + 2 * r_max]])
    return skin, comm_cutoff, box


def large_radius(agg: Agglomerate) -> float:
    """The radius of atom type 1 [m]: the paper's r1, or the largest sphere of a general model."""
    return agg.parameters.r_large if agg.parameters is not None else float(agg.radii.max())


def model_values(agg: Agglomerate, settings: SimulationSettings, timestep: float, coeffs) -> dict[str, Any]:
    """The values of the contact and bond model (``templates/model.lmp.j2``) that every
    deck renders.

    ``timestep`` [s]; ``coeffs``: the bonds' beam mapping
    (:func:`~wrapper.deck.physics.bond_coefficients`)."""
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
    rows = coeffs.rows()  # bpm/rotational: Kr Ks Kt Kb Fcr Fcs Tct Tcb gn gs gr gt per bond
    if musen_bond:
        # MUSEN's bond: E G D L0 sigma tau per bond (the compiled bond_style musen/elastic).
        rows = np.column_stack([
            np.full(len(agg.bonds), binder.youngs_modulus), np.full(len(agg.bonds), binder.shear_modulus),
            2.0 * np.asarray(agg.bond_radii, dtype=float), np.asarray(agg.bond_lengths, dtype=float),
            np.full(len(agg.bonds), binder.normal_strength), np.full(len(agg.bonds), binder.tangential_strength),
        ]).reshape(-1, 6)
    wall = (settings.wall.youngs_modulus, settings.wall.poisson_ratio)
    wall_estar = hertz_estar(part.youngs_modulus, part.poisson_ratio, *wall)
    pair_estar = hertz_estar(part.youngs_modulus, part.poisson_ratio, part.youngs_modulus, part.poisson_ratio)
    musen_contact = contact.model == "musen/hertz-mindlin"

    values = dict(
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
    return values


def render_deck(
    agg: Agglomerate,
    settings: SimulationSettings = SimulationSettings(),
    direction: Any = (0.0, 0.0, 1.0),
    *,
    velocities: np.ndarray | None = None,
    angular_velocities: np.ndarray | None = None,
    steps: int | None = None,
    sample_every: int | None = None,
) -> Deck:
    """Render the deck and data file for compressing ``agg`` along ``direction``.

    The agglomerate is rotated so that the unit vector ``direction`` (in its own frame)
    becomes +z; the platens are perpendicular to z, the lower one touching the lowest
    sphere, the upper one the highest (or ``platen_gap`` away). ``velocities`` and
    ``angular_velocities`` (n, 3), in the agglomerate's frame, start the spheres moving;
    ``steps`` and ``sample_every`` fix the run length and sampling instead of deriving
    them from the deformation (the validation cases use these).
    """
    d = unit_direction(direction)
    comp, part, binder, contact = settings.compression, settings.particles, settings.binder, settings.contact
    rotation = rotation_to_z(d)
    positions = agg.positions @ rotation.T
    radii = agg.radii
    gap = comp.platen_gap
    height = float(np.max(positions[:, 2] + radii) - np.min(positions[:, 2] - radii))
    z_bottom = float(np.min(positions[:, 2] - radii)) - gap
    z_top = float(np.max(positions[:, 2] + radii)) + gap

    coeffs, dt_rayleigh, dt_bonds = step_limits(agg, settings)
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
    n_chunks = max(1, int(math.ceil(steps / chunk)))
    steps = n_chunks * chunk

    skin, comm_cutoff, box = neighbour_geometry(agg, positions, z_bottom, z_top)
    model = model_values(agg, settings, timestep, coeffs)
    values = dict(
        **model,
        n_atoms=len(radii),
        n_bonds=len(agg.bonds),
        direction=d,
        comm_cutoff=comm_cutoff,
        skin=skin,
        timestep=timestep,
        speed=comp.speed,
        z_bottom=z_bottom,
        z_top=z_top,
        height=height,
        sample_every=sample_every,
        dump_every=comp.dump_every,
        thermo_every=max(1, (steps // 50 // sample_every) * sample_every),
        steps=steps,
        chunk=chunk,
        n_chunks=n_chunks,
        travel=steps * comp.speed * timestep,
        platen_gap=gap,
        max_deformation=comp.max_deformation,
    )
    text = environment().get_template(TEMPLATE).render(**values)
    rotate = (lambda a: None if a is None else np.asarray(a, dtype=float) @ rotation.T)
    data = data_file(positions, radii, agg.bonds, part.density, large_radius(agg), box,
                     rotate(velocities), rotate(angular_velocities))
    meta = {
        "direction": list(d),
        "rotation": rotation.tolist(),
        "timestep": timestep,
        "timestep_auto": dt_auto,
        "timestep_rayleigh": dt_rayleigh,
        "timestep_bonds": dt_bonds,
        "steps": steps,
        "sample_every": sample_every,
        "chunk": chunk,
        "n_chunks": n_chunks,
        "z_bottom": z_bottom,
        "z_top": z_top,
        "height": height,
        "speed": comp.speed,
        "max_travel": steps * comp.speed * timestep,
        "platen_gap": gap,
        "n_atoms": len(radii),
        "n_bonds": len(agg.bonds),
        "breakage_rule": binder.breakage_rule,
        "bond_model": binder.bond_model,
        "spin_drag_gamma_small": model["spin_gamma"],  # N m s, type 2
        "rolling_model": contact.rolling_model,
    }
    return Deck(text=text, data=data, meta=meta, plugin=model["plugin"])
