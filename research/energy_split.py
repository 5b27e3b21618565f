"""Where the energy budget of MUSEN's model did not close, and why: the reference's split.

(It split the budget of the sums MUSEN's law gives at the half-step velocities, the
plugin's account until 2026-12-25; the plugin now counts each dissipative force as this
script does, at the full-step velocity: wrapper/run/lammps/plugin/musen_ledger.h, and the
budget closes, docs/compression.md, "Closure, measured".)

The budget of a run (``energy.csv``, ``wrapper.run.energy``) puts in the platens' work (an
impact: the initial kinetic energy) and takes out the stored energies (bonds, contacts,
kinetic), the contacts' four dissipation sums and the broken bonds' energy; ``residual``
is what is left. This script runs the same simulation in the reference integrator
(``reference``: MUSEN's bond and Hertz-Mindlin, the deck's velocity Verlet, to 1e-16 of
LAMMPS over the first steps) and splits that residual by mechanism, exactly.

Velocity Verlet gives each force F_n of step n two half kicks, from v_{n-1/2} to v_{n+1/2},
whose mean is the full-step velocity v_n: the kinetic energy's change over the step,
(m/2)(|v_{n+1/2}|^2 - |v_{n-1/2}|^2) = F_n . v_n dt, is exactly the sum over the forces
of F_n . v_n dt (torques: T_n . w_n dt). So each mechanism m (normal elastic, normal
damping, tangential spring, tangential damping, rolling, bonds; pairs and walls; a
moving wall's forces relative to it, the rest being the platen's work) has an exact work
W_m, and the residual is the sum over the mechanisms of

    part_m = -W_m - (change of m's stored energy) - (m's dissipation as the model accounts it)

(plus the kinetic energy's boundary term, the difference of v_N from v_{N+1/2}). A part is
zero where the model's account of a mechanism is exact; it is the error of the account
where not. The parts:

``normal_elastic``        Hertz's spring against its energy (2/5) F delta: the time step only
``normal_damping``        MUSEN's normal damping sum, F_d v_n dt with the half-step v_{n-1/2}
``tangential_damping``    the same for the tangential damping
``rolling``               the rolling sum mu_r |F_el| r |w_{n-1/2}| dt: a torque that reverses
                          the spin within a step (the issue's chatter) is counted at the full
                          |w| every step while it takes nearly nothing from the spin
``tangential_spring``     Mindlin's spring, sticking or capped where it slides, against its
                          energy (1/2) K_t |u|^2 and the accounted sliding loss
                          |F_t| |u_trial - u| (u_trial with the half-step velocity): of it,
                          ``mindlin`` the energy the stiffness change alone brings where the
                          contact sticks, (1/2) dK_t |u|^2 (K_t follows the overlap), and
                          ``arms`` the moment arms' (the torque with r_i, the contact velocity
                          with r_i |d| / (r_1 + r_2)); the rest is the rotation of the overlap,
                          the sliding account and the time step (a contact that chatters
                          between sticking and sliding from step to step mixes the two, so
                          they are given together)
``bond``                  MUSEN's incremental bond (springs advanced in increments and
                          rotated) and the time step, against its stored energy and the
                          broken bonds' energy at their breaks

``proposed``: the residual with the dissipation sums replaced by the exact works of the
dissipative forces at the full-step velocities, -W (normal and tangential damping,
rolling; sliding as accounted): what the budget would be with that definition.

    python research/energy_split.py --no-rolling --out split.json   # the tables of docs/compression.md
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import reference  # noqa: E402
from reference.musen_bond import musen_bond_energy, musen_bond_forces  # noqa: E402
from reference.musen_contact import (_cross, musen_plane_contacts, musen_pp_forces, musen_pp_geometry,  # noqa: E402
                                     musen_pw_forces)
from reference.simulation import Simulation, _scatter_add  # noqa: E402

#: The mechanisms whose forces are kept apart: p pairs, w walls; n normal, t tangential;
#: el elastic, d damping, s the spring (capped where it slides).
MECHANISMS = ("pn_el", "pn_d", "pt_s", "pt_d", "p_roll", "wn_el", "wn_d", "wt_s", "wt_d", "w_roll", "bond")
PARTS = ("normal_elastic", "normal_damping", "tangential_damping", "rolling", "tangential_spring", "bond")


def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


@dataclass
class _Tangential:
    """One evaluation's tangential springs: contact keys, spheres, the spring's force on
    the first sphere, the torque arms, sliding, the energy and the accounted sliding loss."""

    keys: np.ndarray
    first: np.ndarray
    second: np.ndarray | None  # None: a wall
    force: np.ndarray
    torque_first: np.ndarray
    torque_second: np.ndarray | None
    wall_velocity: np.ndarray | None
    sliding: np.ndarray
    energy: np.ndarray
    sliding_loss: np.ndarray
    arm_excess: np.ndarray | None = None  # pairs: the torque beyond the consistent arm, per sphere


@dataclass
class Split:
    """Running sums of the split [J]."""

    work: dict = field(default_factory=lambda: dict.fromkeys(MECHANISMS, 0.0))
    spring: float = 0.0
    mindlin: float = 0.0
    arms: float = 0.0
    broken_energy: float = 0.0


class SplitSimulation(Simulation):
    """The reference simulation, keeping each mechanism's forces apart (see the module
    docstring); ``split`` holds the running sums."""

    def start_split(self, moving_wall_velocity: float) -> None:
        n = len(self.x)
        self.split = Split()
        self._f = {m: np.zeros((n, 3)) for m in MECHANISMS}
        self._t = {m: np.zeros((n, 3)) for m in MECHANISMS}
        self._fwall = {m: np.zeros(3) for m in MECHANISMS}
        self._moving = np.array([0.0, 0.0, moving_wall_velocity])
        self._springs: list[_Tangential] = []
        self._previous: dict[int, tuple[float, float]] = {}  # key -> (energy, kt)
        self.stored_normal = 0.0
        self.stored_tangential = 0.0
        self._active = True

    def _on(self) -> bool:
        return getattr(self, "_active", False)

    def _compute_forces(self, update_history: bool, setup: bool = True) -> None:
        if self._on():
            for m in MECHANISMS:
                self._f[m][:] = 0.0
                self._t[m][:] = 0.0
                self._fwall[m][:] = 0.0
            self._springs = []
            self.stored_normal = self.stored_tangential = 0.0
        super()._compute_forces(update_history, setup)

    def _musen_pair_forces(self, update_history: bool) -> None:
        self._neighbours()
        self.elastic_energies["pairs"] = 0.0
        if len(self._pairs) == 0:
            return
        i, j = self._pairs[:, 0], self._pairs[:, 1]
        d, overlap, r_eq, m_eq, touch = musen_pp_geometry(self.x[i], self.x[j], self.radius[i], self.radius[j],
                                                          self.mass[i], self.mass[j])
        self._pair_history[~touch] = 0.0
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
        if not self._on():
            return
        n = res.normal_vector
        r1, r2 = self.radius[ti], self.radius[tj]
        spring = res.tang_force - res.tang_damping_force
        for m, f in (("pn_el", n * res.normal_elastic[:, None]), ("pn_d", n * res.normal_damping[:, None]),
                     ("pt_s", spring), ("pt_d", res.tang_damping_force)):
            _scatter_add(self._f[m], ti, f)
            _scatter_add(self._f[m], tj, -f)
        for m, f in (("pt_s", spring), ("pt_d", res.tang_damping_force)):
            t = _cross(n, f)
            _scatter_add(self._t[m], ti, t * r1[:, None])
            _scatter_add(self._t[m], tj, t * r2[:, None])
        _scatter_add(self._t["p_roll"], ti, res.rolling_torque_1)
        _scatter_add(self._t["p_roll"], tj, res.rolling_torque_2)
        dist = np.sqrt(_dot(d[touch], d[touch]))
        excess = (1.0 - dist / (r1 + r2))[:, None]
        t = _cross(n, spring)
        energy_t = 0.5 * res.kt * _dot(res.tang_overlap, res.tang_overlap)
        self._springs.append(_Tangential(ti * len(self.x) + tj, ti, tj, spring, t * r1[:, None], t * r2[:, None],
                                         None, res.sliding, energy_t, res.sliding_loss,
                                         arm_excess=excess))
        self._kt = getattr(self, "_kt", {})
        self._kt.update(zip((ti * len(self.x) + tj).tolist(), res.kt.tolist()))
        self.stored_normal += float(np.sum(0.4 * np.abs(res.normal_elastic) * res.overlap))
        self.stored_tangential += float(energy_t.sum())

    def _musen_wall(self, name, z_plane, normal_z, velocity_z, history, update_history):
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
            self.platen_work += float(res.force[:, 2].sum()) * velocity_z * self.dt
        self.elastic_energies[name] = float(res.elastic_energy.sum())
        _scatter_add(self.f, idx, res.force)
        _scatter_add(self.torque, idx, res.moment_1)
        if self._on():
            n = res.normal_vector
            r = self.radius[idx]
            spring = res.tang_force - res.tang_damping_force
            for m, f in (("wn_el", n * res.normal_elastic[:, None]), ("wn_d", n * res.normal_damping[:, None]),
                         ("wt_s", spring), ("wt_d", res.tang_damping_force)):
                _scatter_add(self._f[m], idx, f)
                self._fwall[m] += f.sum(axis=0) if velocity_z != 0.0 else 0.0
            for m, f in (("wt_s", spring), ("wt_d", res.tang_damping_force)):
                _scatter_add(self._t[m], idx, _cross(n, f) * (-r)[:, None])
            _scatter_add(self._t["w_roll"], idx, res.rolling_torque_1)
            base = -(1 + idx) if velocity_z == 0.0 else -(1 + len(self.x) + idx)
            energy_t = 0.5 * res.kt * _dot(res.tang_overlap, res.tang_overlap)
            self._springs.append(_Tangential(base, idx, None, spring, _cross(n, spring) * (-r)[:, None], None,
                                             np.tile(wall_velocity, (len(idx), 1)), res.sliding, energy_t,
                                             res.sliding_loss))
            self._kt = getattr(self, "_kt", {})
            self._kt.update(zip(base.tolist(), res.kt.tolist()))
            self.stored_normal += float(np.sum(0.4 * np.abs(res.normal_elastic) * res.overlap))
            self.stored_tangential += float(energy_t.sum())
        return float(res.force[:, 2].sum())

    def _musen_bond_forces(self, update_history: bool) -> None:
        state = self.musen_state
        if not self._bonds_stored:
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
        if broken.any() and self._on():  # the plugin's f_broken: each bond's energy at its break
            e = musen_bond_energy(self.b1[idx], self.b2[idx], self.x, state.subset(idx),
                                  self.bond_coefficients.subset(idx))
            self.split.broken_energy += float(e[broken].sum())
        for k in idx[broken]:
            self.record.broken.append((self.step, int(self.b1[k]), int(self.b2[k])))
        self.alive[idx[broken]] = False
        act = ~broken
        a1, a2 = self.b1[idx][act], self.b2[idx][act]
        _scatter_add(self.f, a1, res.force_on_left[act])
        _scatter_add(self.f, a2, -res.force_on_left[act])
        _scatter_add(self.torque, a1, res.torque_on_left[act])
        _scatter_add(self.torque, a2, res.torque_on_right[act])
        if self._on():
            _scatter_add(self._f["bond"], a1, res.force_on_left[act])
            _scatter_add(self._f["bond"], a2, -res.force_on_left[act])
            _scatter_add(self._t["bond"], a1, res.torque_on_left[act])
            _scatter_add(self._t["bond"], a2, res.torque_on_right[act])

    def after_step(self) -> None:
        """The step's works at the full-step velocities (called after the second half kick)."""
        dt, s = self.dt, self.split
        for m in MECHANISMS:
            s.work[m] += (float(np.sum(self._f[m] * self.v) + np.sum(self._t[m] * self.omega))
                          - float(self._fwall[m] @ self._moving)) * dt
        current: dict[int, tuple[float, float]] = {}
        for c in self._springs:
            v = self.v[c.first] if c.second is None else self.v[c.first] - self.v[c.second]
            if c.wall_velocity is not None:
                v = v - c.wall_velocity
            w = _dot(c.force, v) + _dot(c.torque_first, self.omega[c.first])
            if c.second is not None:
                w = w + _dot(c.torque_second, self.omega[c.second])
                s.arms += float(np.sum(_dot(c.torque_first * c.arm_excess, self.omega[c.first])
                                       + _dot(c.torque_second * c.arm_excess, self.omega[c.second]))) * dt
            w = w * dt
            before = np.array([self._previous.get(k, (0.0, 0.0))[0] for k in c.keys.tolist()])
            kt_before = np.array([self._previous.get(k, (0.0, 0.0))[1] for k in c.keys.tolist()])
            kt_now = np.array([self._kt[k] for k in c.keys.tolist()])
            s.spring += float((-w - (c.energy - before) - c.sliding_loss).sum())
            # Mindlin: the energy the stiffness change alone brings, 0.5 dKt |u|^2 with the
            # overlap before the step (none for a new contact), where it sticks
            u2 = np.where(kt_before > 0, 2 * before / np.where(kt_before > 0, kt_before, 1.0), 0.0)
            s.mindlin += float((0.5 * (kt_now - kt_before) * u2)[~c.sliding].sum())
            current.update(zip(c.keys.tolist(), zip(c.energy.tolist(), kt_now.tolist())))
        # a contact that ended: its spring's energy goes without work (K_t -> 0)
        s.spring += sum(e for k, (e, _) in self._previous.items() if k not in current)
        self._previous = current
        self._kt = {}


@dataclass
class Case:
    """A case for the split: a compression or an impact of one agglomerate."""

    label: str
    test: str  # compression or impact
    seed: int = 1
    settings: dict = field(default_factory=dict)
    steps: int | None = None  # None: the whole run (a compression's deck, an impact's max_time)


def _simulation(case: Case):
    from wrapper import generate_agglomerate
    from wrapper.deck.settings import SimulationSettings
    from wrapper.microstructure.io import write_agglomerate
    from wrapper.validation.harness import reference_models

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from lammps_cases import SMALL

    settings = SimulationSettings.from_mapping(case.settings)
    agg = generate_agglomerate(SMALL, case.seed)
    with tempfile.TemporaryDirectory() as work:
        write_agglomerate(agg, Path(work) / "agg")
        ref_agg = reference.read_agglomerate(Path(work) / "agg")
    pair, wall, coeffs, models = reference_models(settings, ref_agg)
    s = settings.to_dict()
    density = s["particles"]["density"]
    if case.test == "compression":
        from wrapper.run.lammps.deck import render_deck

        m = render_deck(agg, settings, (0.0, 0.0, 1.0)).meta
        z = ref_agg.positions[:, 2]
        gap = s["compression"]["platen_gap"]
        sim = SplitSimulation(ref_agg.positions, ref_agg.radii, ref_agg.bonds, coeffs, pair, wall, density,
                              m["timestep"], float(np.min(z - ref_agg.radii)) - gap,
                              float(np.max(z + ref_agg.radii)) + gap, s["compression"]["speed"], **models)
        sim.start_split(-s["compression"]["speed"])
        return sim, m, case.steps or m["steps"]
    from wrapper.run.lammps.deck import render_impact

    m = render_impact(agg, settings, (0.0, 0.0, -1.0)).meta
    velocities = np.tile(np.array(m["velocity_vector"]), (agg.n_particles, 1))
    sim = SplitSimulation(ref_agg.positions, ref_agg.radii, ref_agg.bonds, coeffs, pair, wall, density,
                          m["timestep"], m["z_target"], 1.0, 0.0, velocities=velocities, **models)
    sim.start_split(0.0)
    return sim, m, case.steps or m["max_steps"]


def run_split(case: Case) -> dict:
    """The budget of ``case`` in the reference and its residual's split, as shares of the
    input (the platen work, or the initial kinetic energy) at the end; the largest
    |residual| / input past 1 % deformation (an impact: past the first contact with the
    target), as recorded and as proposed."""
    sim, meta, steps = _simulation(case)
    input0 = sim.kinetic_energy() if case.test == "impact" else 0.0
    d = sim.dissipation
    rows = []
    started = [case.test == "compression"]

    def budget(s):
        bond = float(musen_bond_energy(s.b1, s.b2, s.x, s.musen_state, s.bond_coefficients)[s.alive].sum())
        stored = bond + s.elastic_contact_energy() + s.kinetic_energy() + s.split.broken_energy
        accounted = d.normal_damping + d.tangential_damping + d.sliding + d.rolling
        exact = -sum(s.split.work[m] for m in ("pn_d", "wn_d", "pt_d", "wt_d", "p_roll", "w_roll")) + d.sliding
        work = s.platen_work + input0
        return work, work - stored - accounted, work - stored - exact, bond

    def callback(s):
        s.after_step()
        if case.test == "impact" and s.force_bottom != 0.0:
            started[0] = True
        if s.step % meta["sample_every"] == 0 or s.step == steps:
            work, residual, proposed, _ = budget(s)
            deformation = s.speed * s.step * s.dt / meta["height"] if case.test == "compression" else 0.0
            past = deformation > 0.01 if case.test == "compression" else started[0]
            rows.append((work, residual, proposed, past))

    sim.run(steps, sample_every=10**9, callback=callback)
    work, residual, proposed, bond = budget(sim)
    w, sp = sim.split.work, sim.split
    parts = {
        "normal_elastic": -(w["pn_el"] + w["wn_el"]) - sim.stored_normal,
        "normal_damping": -(w["pn_d"] + w["wn_d"]) - d.normal_damping,
        "tangential_damping": -(w["pt_d"] + w["wt_d"]) - d.tangential_damping,
        "rolling": -(w["p_roll"] + w["w_roll"]) - d.rolling,
        "tangential_spring": sp.spring,
        "bond": -w["bond"] - bond - sp.broken_energy,
    }
    table = np.array([r[:3] for r in rows if r[3]])
    return {
        "label": case.label, "test": case.test, "seed": case.seed, "timestep": meta["timestep"], "steps": steps,
        "input": work, "residual_share": residual / work,
        "max_residual_share": float(np.max(np.abs(table[:, 1] / table[:, 0]))) if len(table) else None,
        "parts_share": {k: v / work for k, v in parts.items()},
        "mindlin_share": -sp.mindlin / work, "arms_share": -sp.arms / work,
        "boundary_share": (residual - sum(parts.values())) / work,
        "accounted_share": {"damping_normal": d.normal_damping / work, "damping_tangential": d.tangential_damping / work,
                            "sliding": d.sliding / work, "rolling": d.rolling / work},
        "exact_share": {"damping_normal": -(w["pn_d"] + w["wn_d"]) / work,
                        "damping_tangential": -(w["pt_d"] + w["wt_d"]) / work,
                        "rolling": -(w["p_roll"] + w["w_roll"]) / work},
        "proposed_residual_share": proposed / work,
        "proposed_max_residual_share": float(np.max(np.abs(table[:, 2] / table[:, 0]))) if len(table) else None,
        "n_broken": len(sim.record.broken),
    }


def default_cases(seeds=(1, 2, 3), no_rolling: bool = True) -> list[Case]:
    fast = {"compression": {"speed": 1.0, "max_deformation": 0.2}}
    cases = [Case(f"compression seed {s}", "compression", s, fast) for s in seeds]
    if no_rolling:
        cases += [Case(f"compression seed {s}, mu_r 0", "compression", s, {**fast, "contact": {"rolling_friction": 0.0}})
                  for s in seeds]
    quick = {"impact": {"velocity": 20.0, "max_time": 2e-4, "settle_time": 2e-5, "sample_time": 1e-6}}
    # as far as LAMMPS ran it (settled after 7,400 steps)
    cases += [Case("impact 20 m/s", "impact", 1, quick, steps=7400),
              Case("impact 20 m/s, mu_r 0", "impact", 1, {**quick, "contact": {"rolling_friction": 0.0}}, steps=7400)]
    return cases


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--no-rolling", action="store_true", help="also each seed with mu_r = 0")
    parser.add_argument("--out", help="JSON file for the results")
    args = parser.parse_args(argv)
    results = []
    for case in default_cases(args.seeds, args.no_rolling):
        result = run_split(case)
        results.append(result)
        print(json.dumps(result), flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
