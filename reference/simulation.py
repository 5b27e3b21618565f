"""The reference DEM system: spheres, contacts, bonds, two platens, velocity Verlet.

One step, in LAMMPS's order (``docs/model.md``):

1. half kick of v and omega with the last forces, drift of x, Richardson update of the
   orientation quaternions with the half-step omega;
2. forces at the new positions (with the half-step velocities): sphere contacts, bonds
   (a bond that meets the breakage rule breaks and acts no more), the fixed lower platen,
   the moving upper platen;
3. second half kick with the new forces.

Before the first step the forces are computed once without touching the contact
histories (LAMMPS's setup). ``resetup_every`` mimics a deck of several ``run`` commands
with setup (``pre yes``), which recomputes the forces from the full-step velocities; the
decks' chunks (``run N pre no``) do not. SI units.

Three options follow MUSEN instead of LAMMPS's granular models:

- ``bond_model="musen"``: MUSEN's elastic solid bond (:mod:`reference.musen_bond`) with
  :class:`~reference.musen_bond.MusenBondCoefficients`. Its history (tangential overlap,
  normal and tangential moments, previous bond vector) advances at every step's force
  evaluation; the setup evaluations (the first one, which sets the previous bond vector
  to x_L - x_R, and those of ``resetup_every``) use it unchanged. The breakage rule is
  checked at every evaluation; a bond that breaks applies no force from then on.
- ``contact="musen"``: MUSEN's Hertz-Mindlin contact law (:mod:`reference.musen_contact`)
  for the sphere pairs and both platens, with its rolling resistance built in; ``pair_model``
  and ``wall_model`` are then :class:`~reference.musen_contact.MusenInteraction`. Pairs:
  src the lower index, dst the higher; a pair touches while ``(r_i + r_j)^2 > |x_j - x_i|^2``
  and loses its tangential overlap when it stops touching. Platens: the lower plane
  ``z = z_bottom`` (normal +z, at rest), the upper plane ``z = z_top - speed (step dt)``
  (normal -z, velocity ``-speed`` from step 0 on); the contact point is the centre's
  projection onto the plane, a sphere touches a plane while its centre lies on the plane's
  side and ``r - |x - contact point| > 0``. The history advances at every step's force
  evaluation; a setup evaluation uses the stored tangential overlaps unchanged and
  dissipates nothing. The energies: :meth:`Simulation.elastic_contact_energy`,
  ``Simulation.dissipation`` (running sums by mechanism), ``Simulation.platen_work``.
- ``rolling="musen"``: MUSEN's rolling resistance: in every force evaluation each sphere
  with a significant omega gets ``-mu_r r_i (sum of the elastic Hertz normal forces of its
  contacts) omega_i/|omega_i|`` (contacts: spheres it overlaps, bonded or not, and the
  platens; the E* of each from the contact model's ``kn = (4/3) E*``). The contact
  models' own rolling resistance must then be off (``mu_roll = 0``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reference import quaternion as quat
from reference.bond import BondCoefficients, bond_forces, breaks
from reference.contact import HISTORY, ContactModel, contact_forces, hertz_elastic_force, hertz_energy, \
    musen_rolling_torque
from reference.musen_bond import MusenBondCoefficients, MusenBondState, musen_bond_energy, musen_bond_forces
from reference.musen_contact import (MusenDissipation, MusenInteraction, musen_plane_contacts, musen_pp_forces,
                                     musen_pp_geometry, musen_pw_forces)

BOND_MODELS = ("bpm/rotational", "musen")
ROLLING_MODELS = ("sds", "musen")
CONTACT_MODELS = ("lammps", "musen")
MUSEN_HISTORY = 3  # the tangential overlap of a MUSEN contact [m]


@dataclass
class Sample:
    step: int
    time: float
    displacement: float
    force_top: float
    force_bottom: float
    bonds_intact: int


@dataclass
class Record:
    """What a run recorded: samples of the platen forces and the broken bonds."""

    samples: list[Sample] = field(default_factory=list)
    broken: list[tuple[int, int, int]] = field(default_factory=list)  # (step, i, j), i < j

    def array(self) -> np.ndarray:
        """Samples as rows (step, time, displacement, force_top, force_bottom, bonds_intact)."""
        return np.array([[s.step, s.time, s.displacement, s.force_top, s.force_bottom, s.bonds_intact]
                         for s in self.samples], dtype=float).reshape(-1, 6)


def _scatter_add(target: np.ndarray, index: np.ndarray, values: np.ndarray) -> None:
    """target[index] += values for (k, 3) values with repeated indices (bincount per axis)."""
    n = len(target)
    for axis in range(3):
        target[:, axis] += np.bincount(index, weights=values[:, axis], minlength=n)


class Simulation:
    """A bonded sphere packing between two platens perpendicular to z.

    Parameters
    ----------
    positions, radii : (n, 3) and (n,) [m]; masses from ``density`` [kg/m^3].
    bonds : (m, 2) sphere indices; ``bond_coefficients`` per bond (in the order of ``bonds``):
        :class:`~reference.bond.BondCoefficients` for ``bond_model="bpm/rotational"``
        (LAMMPS's ``bpm/rotational``, the default), or
        :class:`~reference.musen_bond.MusenBondCoefficients` for ``bond_model="musen"``
        (MUSEN's elastic bond, which carries its own breakage rule and initial lengths).
    pair_model, wall_model : contact coefficients between spheres and with the platens:
        :class:`~reference.contact.ContactModel` (``contact="lammps"``, the default) or
        :class:`~reference.musen_contact.MusenInteraction` (``contact="musen"``).
    dt : time step [s].
    z_bottom, z_top : initial platen heights [m]; the upper one moves at ``-speed`` [m/s].
        ``platens=False`` leaves them out.
    velocities, angular_velocities : initial values (default zero).
    breakage_rule : ``"sum"`` (LAMMPS's ``bpm/rotational``) or ``"musen"`` (MUSEN's two
        criteria), see :mod:`reference.bond`; only for ``bond_model="bpm/rotational"``.
    spin_drag : c of a viscous torque ``-c I / dt omega`` on every sphere (LAMMPS's
        ``fix viscous/sphere``), applied with the other forces; 0 by default.
    rolling : ``"sds"`` (the contact models' own rolling resistance, the default when unset) or
        ``"musen"`` (MUSEN's rolling torque with ``rolling_friction`` mu_r [-]; the contact
        models must have ``mu_roll = 0``, e.g. ``dataclasses.replace(model, mu_roll=0.0)``,
        or a ValueError is raised). With ``contact="musen"`` the rolling resistance is the
        law's own (mu_r of the interactions): ``rolling`` must be left unset and
        ``rolling_friction`` 0.
    contact : ``"lammps"`` (LAMMPS's granular Hertz-Mindlin, :mod:`reference.contact`, the
        default) or ``"musen"`` (MUSEN's Hertz-Mindlin, :mod:`reference.musen_contact`).
    """

    def __init__(self, positions, radii, bonds, bond_coefficients: BondCoefficients | MusenBondCoefficients,
                 pair_model: ContactModel, wall_model: ContactModel, density: float, dt: float,
                 z_bottom: float = 0.0, z_top: float = 0.0, speed: float = 0.0, *, platens: bool = True,
                 velocities=None, angular_velocities=None, skin: float | None = None,
                 breakage_rule: str = "sum", spin_drag: float = 0.0, bond_model: str = "bpm/rotational",
                 rolling: str | None = None, rolling_friction: float = 0.0, contact: str = "lammps") -> None:
        if contact not in CONTACT_MODELS:
            raise ValueError(f"unknown contact model {contact!r} (one of {', '.join(CONTACT_MODELS)})")
        if contact == "musen":
            if rolling is not None:
                raise ValueError("contact='musen' has MUSEN's rolling resistance built in (mu_r of the "
                                 f"MusenInteraction): leave rolling unset, not {rolling!r}")
            if rolling_friction != 0.0:
                raise ValueError("contact='musen' takes mu_r from the MusenInteraction: rolling_friction must be 0")
            for name, model in (("pair_model", pair_model), ("wall_model", wall_model)):
                if not isinstance(model, MusenInteraction):
                    raise TypeError(f"contact='musen' needs a MusenInteraction as {name}, not {type(model).__name__}")
        else:
            for name, model in (("pair_model", pair_model), ("wall_model", wall_model)):
                if not isinstance(model, ContactModel):
                    raise TypeError(f"contact='lammps' needs a ContactModel as {name}, not {type(model).__name__}")
            rolling = "sds" if rolling is None else rolling
        self.contact = contact
        if bond_model not in BOND_MODELS:
            raise ValueError(f"unknown bond model {bond_model!r} (one of {', '.join(BOND_MODELS)})")
        wanted = MusenBondCoefficients if bond_model == "musen" else BondCoefficients
        if not isinstance(bond_coefficients, wanted):
            raise TypeError(f"bond_model={bond_model!r} needs {wanted.__name__}, "
                            f"not {type(bond_coefficients).__name__}")
        if contact == "lammps" and rolling not in ROLLING_MODELS:
            raise ValueError(f"unknown rolling model {rolling!r} (one of {', '.join(ROLLING_MODELS)})")
        if contact == "lammps" and rolling == "musen" and (pair_model.mu_roll != 0.0 or wall_model.mu_roll != 0.0):
            raise ValueError("rolling='musen' needs the contact models' own rolling resistance off (mu_roll = 0)")
        self.bond_model, self.rolling, self.rolling_friction = bond_model, rolling, float(rolling_friction)
        self.x = np.array(positions, dtype=float)
        n = len(self.x)
        self.radius = np.asarray(radii, dtype=float)
        self.mass = density * 4.0 / 3.0 * np.pi * self.radius**3
        self.inertia = 0.4 * self.radius**2 * self.mass
        self.v = np.zeros((n, 3)) if velocities is None else np.array(velocities, dtype=float)
        self.omega = np.zeros((n, 3)) if angular_velocities is None else np.array(angular_velocities, dtype=float)
        self.q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        bonds = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
        self.b1, self.b2 = np.minimum(bonds[:, 0], bonds[:, 1]), np.maximum(bonds[:, 0], bonds[:, 1])
        self.bond_coefficients = bond_coefficients
        self.breakage_rule = breakage_rule
        self.spin_gamma = spin_drag * self.inertia / float(dt)
        self.alive = np.ones(len(bonds), dtype=bool)
        self.r0_length = np.zeros(len(bonds))
        self.r0_unit = np.zeros((len(bonds), 3))
        self.musen_state = MusenBondState.zeros(len(bonds)) if bond_model == "musen" else None
        self.pair_model, self.wall_model = pair_model, wall_model
        self.dt = float(dt)
        self.z_bottom, self.z_top, self.speed = float(z_bottom), float(z_top), float(speed)
        self.platens = platens
        self.step = 0
        self.record = Record()
        self.skin = 0.2 * float(self.radius.min()) if skin is None else skin
        self._history_width = MUSEN_HISTORY if contact == "musen" else HISTORY
        self._pairs = np.empty((0, 2), dtype=np.int64)
        self._pair_history = np.zeros((0, self._history_width))
        self._x_at_build = None
        self.bottom_history = np.zeros((n, self._history_width))
        self.top_history = np.zeros((n, self._history_width))
        # contact="musen": running sums of the dissipated energies, the elastic energies of the
        # last force evaluation (pairs, lower and upper platen) and the platens' work [J].
        self.dissipation = MusenDissipation() if contact == "musen" else None
        self.elastic_energies = {"pairs": 0.0, "bottom": 0.0, "top": 0.0}
        self.platen_work = 0.0
        self._plane_shift_prev = 0.0
        self._wall_velocity = 0.0
        self.f = np.zeros((n, 3))
        self.torque = np.zeros((n, 3))
        self.rolling_load = np.zeros(n)  # sum of the elastic normal contact forces per sphere [N] (rolling="musen")
        self.force_top = self.force_bottom = 0.0
        self._bonds_stored = False
        self._compute_forces(update_history=False)

    # ------------------------------------------------------------------ contacts
    def _neighbours(self) -> None:
        """Verlet list of sphere pairs within r_i + r_j + skin; histories carried over."""
        if self._x_at_build is not None:
            moved = np.max(np.sum((self.x - self._x_at_build) ** 2, axis=1), initial=0.0)
            if moved <= (0.5 * self.skin) ** 2:
                return
        n = len(self.x)
        i, j = np.triu_indices(n, 1)
        d2 = np.sum((self.x[i] - self.x[j]) ** 2, axis=1)
        near = d2 < (self.radius[i] + self.radius[j] + self.skin) ** 2
        pairs = np.stack([i[near], j[near]], axis=1)
        history = np.zeros((len(pairs), self._history_width))
        if len(self._pairs) and len(pairs):
            old = self._pairs[:, 0] * n + self._pairs[:, 1]
            new = pairs[:, 0] * n + pairs[:, 1]
            pos = np.searchsorted(old, new)
            pos = np.minimum(pos, len(old) - 1)
            found = old[pos] == new
            history[found] = self._pair_history[pos[found]]
        self._pairs, self._pair_history = pairs, history
        self._x_at_build = self.x.copy()

    def _pair_forces(self, update_history: bool) -> None:
        self._neighbours()
        if len(self._pairs) == 0:
            return
        i, j = self._pairs[:, 0], self._pairs[:, 1]
        dx = self.x[i] - self.x[j]
        rsq = np.einsum("ij,ij->i", dx, dx)
        radsum = self.radius[i] + self.radius[j]
        touch = rsq < radsum**2
        self._pair_history[~touch] = 0.0
        if not touch.any():
            return
        ti, tj = i[touch], j[touch]
        if self.rolling == "musen":
            ri, rj = self.radius[ti], self.radius[tj]
            load = hertz_elastic_force(self.pair_model, radsum[touch] - np.sqrt(rsq[touch]), ri * rj / (ri + rj))
            n = len(self.x)
            self.rolling_load += np.bincount(ti, weights=load, minlength=n) + np.bincount(tj, weights=load, minlength=n)
        mi, mj = self.mass[ti], self.mass[tj]
        res = contact_forces(dx[touch], np.sqrt(rsq[touch]), self.radius[ti], self.radius[tj], self.v[ti], self.v[tj],
                             self.omega[ti], self.omega[tj], mi * mj / (mi + mj), self._pair_history[touch],
                             self.pair_model, self.dt, update_history, pair=True)
        self._pair_history[touch] = res.history
        _scatter_add(self.f, ti, res.force)
        _scatter_add(self.f, tj, -res.force)
        _scatter_add(self.torque, ti, res.torque_i)
        _scatter_add(self.torque, tj, res.torque_j)

    def _bond_forces(self) -> None:
        if not self._bonds_stored:
            # The reference state: from the higher-index sphere to the lower-index one.
            d = self.x[self.b1] - self.x[self.b2]
            self.r0_length = np.sqrt(np.einsum("ij,ij->i", d, d))
            self.r0_unit = d * (1.0 / self.r0_length)[:, None]
            self._bonds_stored = True
        idx = np.flatnonzero(self.alive)
        if len(idx) == 0:
            return
        res = bond_forces(self.b1[idx], self.b2[idx], self.x, self.v, self.omega, self.q, self.r0_length[idx],
                          self.r0_unit[idx], self.bond_coefficients.subset(idx))
        broken = breaks(res, self.breakage_rule)
        for k in idx[broken]:
            self.record.broken.append((self.step, int(self.b1[k]), int(self.b2[k])))
        self.alive[idx[broken]] = False
        act = ~broken
        a1, a2 = self.b1[idx][act], self.b2[idx][act]
        _scatter_add(self.f, a1, -res.force_on_2[act])
        _scatter_add(self.f, a2, res.force_on_2[act])
        _scatter_add(self.torque, a1, res.torque_on_1[act])
        _scatter_add(self.torque, a2, res.torque_on_2[act])

    def _musen_bond_forces(self, update_history: bool) -> None:
        state = self.musen_state
        if not self._bonds_stored:
            # MUSEN's PrevBond at the start: the bond vector x_L - x_R (L the lower index).
            state.prev_bond[:] = self.x[self.b1] - self.x[self.b2]
            self._bonds_stored = True
        idx = np.flatnonzero(self.alive)
        if len(idx) == 0:
            return
        res = musen_bond_forces(self.b1[idx], self.b2[idx], self.x, self.v, self.omega, state.subset(idx),
                                self.bond_coefficients.subset(idx), self.dt, increment=update_history)
        if update_history:
            state.assign(idx, res.state)
        broken = res.broken
        for k in idx[broken]:
            self.record.broken.append((self.step, int(self.b1[k]), int(self.b2[k])))
        self.alive[idx[broken]] = False
        act = ~broken
        a1, a2 = self.b1[idx][act], self.b2[idx][act]
        _scatter_add(self.f, a1, res.force_on_left[act])
        _scatter_add(self.f, a2, -res.force_on_left[act])
        _scatter_add(self.torque, a1, res.torque_on_left[act])
        _scatter_add(self.torque, a2, res.torque_on_right[act])

    def _wall(self, dz: np.ndarray, touch: np.ndarray, history: np.ndarray, wall_velocity: float,
              update_history: bool) -> float:
        """Contacts with a plane; ``dz`` from the plane to the centres along z. Returns sum fz."""
        history[~touch] = 0.0
        idx = np.flatnonzero(touch)
        if len(idx) == 0:
            return 0.0
        dx = np.zeros((len(idx), 3))
        dx[:, 2] = dz[idx]
        vwall = np.zeros((len(idx), 3))
        vwall[:, 2] = wall_velocity
        res = contact_forces(dx, np.abs(dz[idx]), self.radius[idx], np.zeros(len(idx)), self.v[idx], vwall,
                             self.omega[idx], np.zeros((len(idx), 3)), self.mass[idx], history[idx],
                             self.wall_model, self.dt, update_history, pair=False)
        history[idx] = res.history
        _scatter_add(self.f, idx, res.force)
        _scatter_add(self.torque, idx, res.torque_i)
        if self.rolling == "musen":
            rad = self.radius[idx]
            self.rolling_load[idx] += hertz_elastic_force(self.wall_model, rad - np.abs(dz[idx]), rad)
        return float(res.force[:, 2].sum())

    def _platen_forces(self, update_history: bool, setup: bool) -> None:
        z = self.x[:, 2]
        dz = z - self.z_bottom
        self.force_bottom = self._wall(dz, dz * dz < self.radius**2, self.bottom_history, 0.0, update_history)
        # The upper platen: a plane moving down; its velocity is the backward difference of
        # its position (zero at the very first setup, as in LAMMPS).
        shift = (-self.speed) * (self.step * self.dt)
        if not setup or self.step == 0:
            self._wall_velocity = (shift - self._plane_shift_prev) / self.dt if self.step > 0 else 0.0
            self._plane_shift_prev = shift
        gap = (self.z_top + shift) - z  # centre below the plane: gap >= 0
        matched = gap >= 0.0
        touch = matched & (gap < self.radius)
        # Spheres beyond the plane are skipped with their history kept.
        kept = self.top_history[~matched].copy()
        total = self._wall(-gap, touch, self.top_history, self._wall_velocity, update_history)
        self.top_history[~matched] = kept
        self.force_top = -total

    def _musen_pair_forces(self, update_history: bool) -> None:
        """MUSEN's Hertz-Mindlin between touching spheres (src = i < j = dst)."""
        self._neighbours()
        self.elastic_energies["pairs"] = 0.0
        if len(self._pairs) == 0:
            return
        i, j = self._pairs[:, 0], self._pairs[:, 1]
        d, overlap, r_eq, m_eq, touch = musen_pp_geometry(self.x[i], self.x[j], self.radius[i], self.radius[j],
                                                          self.mass[i], self.mass[j])
        self._pair_history[~touch] = 0.0  # a collision that ends is removed with its overlap
        if not touch.any():
            return
        ti, tj = i[touch], j[touch]
        res = musen_pp_forces(d[touch], overlap[touch], self.radius[ti], self.radius[tj], self.v[ti], self.v[tj],
                              self.omega[ti], self.omega[tj], r_eq[touch], m_eq[touch], self._pair_history[touch],
                              self.pair_model, self.dt, increment=update_history)
        self._pair_history[touch] = res.tang_overlap
        if update_history:
            self.dissipation.add(res)
        self.elastic_energies["pairs"] = float(res.elastic_energy.sum())
        _scatter_add(self.f, ti, res.force)
        _scatter_add(self.f, tj, -res.force)
        _scatter_add(self.torque, ti, res.moment_1)
        _scatter_add(self.torque, tj, res.moment_2)

    def _musen_wall(self, name: str, z_plane: float, normal_z: float, velocity_z: float, history: np.ndarray,
                    update_history: bool) -> float:
        """MUSEN's Hertz-Mindlin with one plane perpendicular to z; returns sum fz on the spheres."""
        normal = np.array([0.0, 0.0, normal_z])
        point, touch = musen_plane_contacts(self.x, self.radius, np.array([0.0, 0.0, z_plane]), normal)
        history[~touch] = 0.0
        self.elastic_energies[name] = 0.0
        idx = np.flatnonzero(touch)
        if len(idx) == 0:
            return 0.0
        wall_velocity = np.array([0.0, 0.0, velocity_z])
        res = musen_pw_forces(self.x[idx], point[idx], self.radius[idx], self.mass[idx], self.v[idx],
                              self.omega[idx], wall_velocity, normal, history[idx], self.wall_model, self.dt,
                              increment=update_history)
        history[idx] = res.tang_overlap
        if update_history:
            self.dissipation.add(res)
            # The wall's work on the spheres over the step, with this evaluation's force.
            self.platen_work += float(res.force[:, 2].sum()) * velocity_z * self.dt
        self.elastic_energies[name] = float(res.elastic_energy.sum())
        _scatter_add(self.f, idx, res.force)
        _scatter_add(self.torque, idx, res.moment_1)
        return float(res.force[:, 2].sum())

    def _musen_platen_forces(self, update_history: bool) -> None:
        self.force_bottom = self._musen_wall("bottom", self.z_bottom, 1.0, 0.0, self.bottom_history, update_history)
        z_top = self.z_top - self.speed * (self.step * self.dt)
        self.force_top = -self._musen_wall("top", z_top, -1.0, -self.speed, self.top_history, update_history)

    def _compute_forces(self, update_history: bool, setup: bool = True) -> None:
        self.f[:] = 0.0
        self.torque[:] = 0.0
        if self.rolling == "musen":
            self.rolling_load[:] = 0.0
        if self.contact == "musen":
            self._musen_pair_forces(update_history)
        else:
            self._pair_forces(update_history)
        if self.bond_model == "musen":
            self._musen_bond_forces(update_history)
        else:
            self._bond_forces()
        if self.platens and self.contact == "musen":
            self._musen_platen_forces(update_history)
        elif self.platens:
            self._platen_forces(update_history, setup)
        if self.rolling == "musen":
            self.torque += musen_rolling_torque(self.omega, self.radius, self.rolling_load, self.rolling_friction)
        self.torque -= self.spin_gamma[:, None] * self.omega

    # ------------------------------------------------------------------ time stepping
    def _sample(self) -> None:
        t = self.step * self.dt
        self.record.samples.append(Sample(self.step, t, self.speed * t, self.force_top, self.force_bottom,
                                          int(self.alive.sum())))

    def run(self, steps: int, *, sample_every: int = 1, resetup_every: int | None = None, callback=None) -> Record:
        """Advance ``steps`` steps; sample every ``sample_every`` steps (and at step 0).

        ``resetup_every``: recompute the forces every so many steps as LAMMPS's setup of a
        new ``run`` does (full-step velocities, no history increments). The decks' chunks
        (``run N pre no``) skip that setup, so they need none.
        """
        half = 0.5 * self.dt
        if self.step == 0 and not self.record.samples:
            self._sample()
        for _ in range(steps):
            if resetup_every and self.step > 0 and self.step % resetup_every == 0:
                self._compute_forces(update_history=False, setup=True)  # a new `run` with setup
            self.step += 1
            self.v += (half / self.mass)[:, None] * self.f
            self.x += self.dt * self.v
            self.omega += (half / self.inertia)[:, None] * self.torque
            self.q = quat.integrate(self.q, self.omega, self.dt)
            self._compute_forces(update_history=True, setup=False)
            self.v += (half / self.mass)[:, None] * self.f
            self.omega += (half / self.inertia)[:, None] * self.torque
            if self.step % sample_every == 0:
                self._sample()
            if callback is not None:
                callback(self)
        return self.record

    # ------------------------------------------------------------------ energy
    def kinetic_energy(self) -> float:
        return float(0.5 * np.sum(self.mass * np.sum(self.v**2, axis=1))
                     + 0.5 * np.sum(self.inertia * np.sum(self.omega**2, axis=1)))

    def contact_energy(self) -> float:
        """Elastic energy of the sphere contacts [J] (Hertz; with ``contact="musen"`` MUSEN's
        normal and tangential energy of the pairs at the last force evaluation)."""
        if self.contact == "musen":
            return self.elastic_energies["pairs"]
        if len(self._pairs) == 0:
            return 0.0
        i, j = self._pairs[:, 0], self._pairs[:, 1]
        r = np.sqrt(np.sum((self.x[i] - self.x[j]) ** 2, axis=1))
        ri, rj = self.radius[i], self.radius[j]
        return float(hertz_energy(self.pair_model, ri + rj - r, ri * rj / (ri + rj)).sum())

    def elastic_contact_energy(self) -> float:
        """Elastic energy of all MUSEN contacts, pairs and platens, at the last force evaluation
        [J]: ``(2/5) |Fc| delta + (1/2) Kt |u|^2`` each (``contact="musen"`` only)."""
        if self.contact != "musen":
            raise ValueError("elastic_contact_energy() is for contact='musen'; see contact_energy()")
        return float(sum(self.elastic_energies.values()))

    def bond_normal_energy(self) -> float:
        """Elastic energy of the bonds' normal springs, 0.5 Kr (r - r0)^2 [J]
        (MUSEN's bond: Kr = E A/L0, r0 = L0)."""
        d = self.x[self.b1] - self.x[self.b2]
        if self.bond_model == "musen":
            c = self.bond_coefficients
            stretch = np.sqrt(np.sum(d * d, axis=1)) - c.initial_length
            return float(0.5 * np.sum((c.youngs_modulus * c.area / c.initial_length * stretch**2)[self.alive]))
        stretch = np.sqrt(np.sum(d * d, axis=1)) - self.r0_length
        return float(0.5 * np.sum((self.bond_coefficients.kr * stretch**2)[self.alive]))

    def bond_energy(self) -> float:
        """Elastic energy of the intact MUSEN bonds [J], normal, shear, twisting and bending
        (:func:`reference.musen_bond.musen_bond_energy`); ``bond_model="musen"`` only."""
        if self.bond_model != "musen":
            raise ValueError("bond_energy() is for bond_model='musen'; see bond_normal_energy()")
        e = musen_bond_energy(self.b1, self.b2, self.x, self.musen_state, self.bond_coefficients)
        return float(e[self.alive].sum())
