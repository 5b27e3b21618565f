"""The validation cases: LAMMPS (the project's decks) against ``reference/`` and theory.

Each case returns rows ``(case, quantity, lammps, reference, analytic, error, passed)``.
``error`` is the relative difference that decides ``passed``: against the analytic value
where there is one, otherwise between LAMMPS and the reference. Units are SI and named in
the quantity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import reference
from wrapper.deck.settings import SimulationSettings
from wrapper.microstructure import AgglomerateParameters, generate_agglomerate
from wrapper.validation.harness import hand_made, hertz_contact_time, relative_error, run_both, run_impact_both

R = 0.25e-3  # sphere radius of the one- and two-sphere cases [m]
AWAY = {"platen_gap": 1e-3, "speed": 1e-6}  # platens that never reach the spheres


@dataclass(frozen=True)
class Plot:
    """A figure of the validation report: series of (label, x, y, line style)."""

    title: str
    xlabel: str
    ylabel: str
    series: list


@dataclass(frozen=True)
class Row:
    case: str
    quantity: str
    lammps: float | None
    reference: float | None
    analytic: float | None
    error: float
    tolerance: float

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.error) and self.error <= self.tolerance)


def _row(case, quantity, lmp, ref, analytic=None, tol=1e-3, ref_tol=None) -> list[Row]:
    """One row against theory (if any) and, with ``ref_tol``, one between the two codes."""
    rows = []
    if analytic is not None:
        rows.append(Row(case, quantity, lmp, ref, analytic, relative_error(lmp, analytic), tol))
        if ref_tol is not None:
            rows.append(Row(case, quantity + " (LAMMPS vs reference)", lmp, ref, None, relative_error(ref, lmp), ref_tol))
    else:
        rows.append(Row(case, quantity, lmp, ref, None, relative_error(ref, lmp), tol if ref_tol is None else ref_tol))
    return rows


def _settings(**sections) -> SimulationSettings:
    """The LAMMPS-native model (profile ``lammps``: bpm/rotational) with some values changed;
    cases 1-7 check it, case 8 the compiled MUSEN models of the default."""
    s = SimulationSettings.from_mapping({"profile": "lammps"})
    for name, values in sections.items():
        s = s.replace(name, **values)
    return s


# --------------------------------------------------------------------- 1. collision
def _collision(e: float, dt: float = 2e-9, speed: float = 0.5, steps: int = 2500):
    agg = hand_made([[-R - 2e-7, 0, 0], [R + 2e-7, 0, 0]], [R, R])
    settings = _settings(contact={"restitution": e, "friction": 0.0},
                         compression={**AWAY, "timestep": dt})
    v = np.array([[speed, 0, 0], [-speed, 0, 0]])
    both = run_both(agg, settings, steps=steps, dump_every=1, velocities=v)

    def measure(frames):
        gap = np.linalg.norm(frames.x[:, 0] - frames.x[:, 1], axis=1) - 2 * R
        touching = np.flatnonzero(gap < 0)
        t_c = (touching[-1] - touching[0] + 1) * dt
        vrel = frames.v[:, 0, 0] - frames.v[:, 1, 0]
        return t_c, -vrel[-1] / vrel[0]

    return both, measure(both.lammps_frames), measure(both.reference_frames)


def case_collision(plots: list | None = None) -> list[Row]:
    plots = [] if plots is None else plots
    rows: list[Row] = []
    p = SimulationSettings().particles
    m = p.density * 4 / 3 * math.pi * R**3
    e_star = p.youngs_modulus / (2 * (1 - p.poisson_ratio**2))
    both, (tl, el), (tr, er) = _collision(1.0)
    t_hertz = hertz_contact_time(m / 2, 4 / 3 * e_star, R / 2, 1.0)
    rows += _row("1 collision", "contact time, e = 1 [s]", tl, tr, t_hertz, tol=0.01, ref_tol=1e-6)
    rows += _row("1 collision", "restitution, e = 1", el, er, 1.0, tol=1e-3, ref_tol=1e-6)
    both, (tl, el), (tr, er) = _collision(0.5)
    dt = both.meta["timestep"]
    plots.append(Plot("1 collision, e = 0.5", "time [us]", "contact force on sphere 1 [N]", [
        ("LAMMPS", both.lammps_frames.step * dt * 1e6, -both.lammps_frames.f[:, 0, 0], "-"),
        ("reference", both.reference_frames.step * dt * 1e6, -both.reference_frames.f[:, 0, 0], "--")]))
    rows += _row("1 collision", "restitution, e = 0.5", el, er, 0.5, tol=0.02, ref_tol=1e-6)
    rows += _row("1 collision", "contact time, e = 0.5 [s]", tl, tr, None, ref_tol=1e-6)
    return rows


# --------------------------------------------------------------------- 2-3. one bond
L0 = 2 * R + 1e-4  # bond length [m]
WEAK = {"normal_strength": 5e6, "tangential_strength": 5e6, "damping_ratio": 0.0}


def _bond_case(v=None, w=None, steps=600, dt=1e-8):
    agg = hand_made([[-L0 / 2, 0, 0], [L0 / 2, 0, 0]], [R, R], [(0, 1)])
    settings = _settings(binder=WEAK, contact={"friction": 0.0}, compression={**AWAY, "timestep": dt})
    both = run_both(agg, settings, steps=steps, dump_every=1, velocities=v, angular_velocities=w)
    # The four breakage ratios along the reference trajectory, from its own bond model.
    sim = both.simulation
    frames = both.reference_frames
    c = sim.bond_coefficients
    ratios = []
    for k in range(len(frames.step)):
        res = reference.bond_forces(np.array([0]), np.array([1]), frames.x[k], frames.v[k], frames.omega[k],
                                    both.quaternions[k], sim.r0_length, sim.r0_unit, c)
        ratios.append([res.normal[0] / c.fcr[0], res.shear[0] / c.fcs[0], res.bending[0] / c.tcb[0],
                       res.twisting[0] / c.tct[0], res.normal_ratio[0], res.shear_ratio[0]])
    return agg, settings, both, np.array(ratios)


def _coefficients(settings):
    b = settings.binder
    a, i = math.pi * (0.4 * R) ** 2, math.pi * (0.4 * R) ** 4 / 4
    return dict(EA=b.youngs_modulus * a, GA=b.shear_modulus * a, kr=b.youngs_modulus * a / L0,
                ks=b.shear_modulus * a / L0, kb=b.youngs_modulus * i / L0, kt=b.shear_modulus * 2 * i / L0,
                fcr=b.normal_strength * a, tct=b.tangential_strength * 2 * i / (0.4 * R),
                tcb=b.normal_strength * i / (0.4 * R), fcs=b.tangential_strength * a)


def _break_step(broken):
    return broken[0][0] if broken else None


def _slope(x, y):
    return float(np.polyfit(x, y, 1)[0])


def case_bond_tension(plots: list | None = None) -> list[Row]:
    plots = [] if plots is None else plots
    v = np.array([[-3.0, 0, 0], [3.0, 0, 0]])
    _, settings, both, _ = _bond_case(v=v, steps=400)
    k = _coefficients(settings)
    rows: list[Row] = []

    def stiffness(frames, broken_at):
        strain = (frames.x[:, 1, 0] - frames.x[:, 0, 0] - L0) / L0
        force = frames.f[:, 1, 0] * -1.0  # the bond pulls sphere 2 back: -fx is the tension
        upto = min(broken_at, len(strain)) - 1
        keep = slice(1, int(0.8 * upto))
        return _slope(strain[keep], force[keep]), strain[broken_at - 1]

    bl, br = _break_step(both.lammps_broken), _break_step(both.reference_broken)
    (sl, el), (sr, er) = stiffness(both.lammps_frames, bl), stiffness(both.reference_frames, br)
    series = []
    for label, frames, style in (("LAMMPS", both.lammps_frames, "-"), ("reference", both.reference_frames, "--")):
        strain = (frames.x[:, 1, 0] - frames.x[:, 0, 0] - L0) / L0
        series.append((label, strain * 100, -frames.f[:, 1, 0], style))
    series.append(("E A x strain", series[0][1], k["EA"] * series[0][1] / 100, ":"))
    plots.append(Plot("2 bond pulled apart", "strain [%]", "bond force [N]", series))
    rows += _row("2 bond tension", "force / strain = E A [N]", sl, sr, k["EA"], tol=0.01, ref_tol=1e-6)
    rows += _row("2 bond tension", "strain at breakage", el, er, WEAK["normal_strength"] / settings.binder.youngs_modulus,
                 tol=0.02, ref_tol=1e-6)
    rows.append(Row("2 bond tension", "breakage step", bl, br, None, relative_error(br, bl), 0.0))
    return rows


def _angle(frames, axis):
    rel = frames.omega[:, 0, axis] - frames.omega[:, 1, axis]
    return np.concatenate([[0.0], np.cumsum(0.5 * (rel[1:] + rel[:-1]))])


def case_bond_modes(plots: list | None = None) -> list[Row]:
    plots = [] if plots is None else plots
    rows: list[Row] = []
    settings = _settings(binder=WEAK)
    k = _coefficients(settings)

    # Twist: equal and opposite spins about the bond axis.
    w = np.array([[2e4, 0, 0], [-2e4, 0, 0]])
    _, _, both, ratios = _bond_case(w=w, steps=800)
    dt = both.meta["timestep"]

    def twist(frames, broken_at):
        psi = _angle(frames, 0) * dt
        torque = -frames.torque[:, 0, 0]
        keep = slice(1, int(0.8 * broken_at))
        return _slope(psi[keep], torque[keep]), psi[broken_at - 1]

    bl, br = _break_step(both.lammps_broken), _break_step(both.reference_broken)
    (sl, al), (sr, ar) = twist(both.lammps_frames, bl), twist(both.reference_frames, br)
    plots.append(Plot("3 bond twisted", "twist angle [rad]", "torque on sphere 1 [N m]", [
        ("LAMMPS", _angle(both.lammps_frames, 0) * dt, -both.lammps_frames.torque[:, 0, 0], "-"),
        ("reference", _angle(both.reference_frames, 0) * dt, -both.reference_frames.torque[:, 0, 0], "--")]))
    rows += _row("3 bond twist", "torque / angle = G J / L [N m/rad]", sl, sr, k["kt"], tol=0.01, ref_tol=1e-4)
    rows += _row("3 bond twist", "angle at breakage [rad]", al, ar, k["tct"] / k["kt"], tol=0.02, ref_tol=1e-4)

    # Bending: equal and opposite spins about an axis across the bond.
    w = np.array([[0, 1.5e4, 0], [0, -1.5e4, 0]])
    _, _, both, ratios = _bond_case(w=w, steps=900)

    def bend(frames, broken_at):
        theta = _angle(frames, 1) * dt
        torque = -frames.torque[:, 0, 1]
        keep = slice(1, int(0.5 * broken_at))
        return _slope(theta[keep], torque[keep]), theta[broken_at - 1]

    bl, br = _break_step(both.lammps_broken), _break_step(both.reference_broken)
    (sl, al), (sr, ar) = bend(both.lammps_frames, bl), bend(both.reference_frames, br)
    rows += _row("3 bond bending", "torque / angle = E I / L [N m/rad]", sl, sr, k["kb"], tol=0.01, ref_tol=1e-4)
    rows += _row("3 bond bending", "angle at breakage [rad]", al, ar, None, ref_tol=1e-3)
    rows += _rule_rows("3 bond bending", ratios, br)

    # Shear: equal and opposite velocities across the bond. (The pair then turns as a
    # dumbbell, so the shear does not grow to breakage; the stiffness is the check.)
    v = np.array([[0, 1.0, 0], [0, -1.0, 0]])
    _, _, both, ratios = _bond_case(v=v, steps=60)

    def shear(frames):
        disp = frames.x[:, 1, 1] - frames.x[:, 0, 1]
        force = frames.f[:, 1, 1]
        return abs(_slope(disp[1:20], force[1:20]))

    sl, sr = shear(both.lammps_frames), shear(both.reference_frames)
    rows += _row("3 bond shear", "initial force / displacement = G A / L [N/m]", sl, sr, k["ks"], tol=0.05, ref_tol=1e-4)

    # Combined: tension and twist together.
    v = np.array([[-1.5, 0, 0], [1.5, 0, 0]])
    w = np.array([[1e4, 0, 0], [-1e4, 0, 0]])
    _, _, both, ratios = _bond_case(v=v, w=w, steps=600)
    bl, br = _break_step(both.lammps_broken), _break_step(both.reference_broken)
    rows.append(Row("3 tension + twist", "breakage step", bl, br, None, relative_error(br, bl), 0.0))
    rows += _rule_rows("3 tension + twist", ratios, br)
    return rows


def _rule_rows(case: str, ratios: np.ndarray, broken_at: int) -> list[Row]:
    """LAMMPS's linear sum against MUSEN's two criteria at the last intact step."""
    fr, fs, tb, tt = ratios[broken_at - 1][:4]
    lammps_sum = max(0.0, fr + fs + tb + tt)
    musen = max(fr + tb, fs + tt)  # normal+bending, shear+twisting (Fcr = sigma A etc.)
    return [
        Row(case, "LAMMPS breakage sum at the last intact step (< 1, next step >= 1)", lammps_sum, lammps_sum,
            None, 0.0 if lammps_sum < 1.0 else math.inf, 0.0),
        Row(case, "MUSEN's criterion there (MUSEN breaks at 1)", musen, musen, None, 0.0, math.inf),
    ]


# --------------------------------------------------------------------- 4. platen
def case_platen(plots: list | None = None) -> list[Row]:
    plots = [] if plots is None else plots
    agg = hand_made([[0.0, 0.0, 0.0]], [R])
    dt, speed, steps = 5e-8, 0.05, 4000
    settings = _settings(compression={"timestep": dt, "speed": speed, "platen_gap": 0.0})
    both = run_both(agg, settings, steps=steps, sample_every=20)
    lmp, ref = both.lammps_samples, both.reference_samples
    tail = slice(int(0.8 * len(lmp)), None)
    e_star = 1 / ((1 - 0.21**2) / 6e10 + (1 - 0.3**2) / 2.1e11)
    d = lmp[tail, 2]
    analytic = float(np.mean(4 / 3 * e_star * math.sqrt(R) * (d / 2) ** 1.5))
    hertz = 4 / 3 * e_star * math.sqrt(R) * (lmp[:, 2] / 2) ** 1.5
    plots.append(Plot("4 sphere between the platens", "platen travel [um]", "upper platen force [N]", [
        ("LAMMPS", lmp[:, 2] * 1e6, lmp[:, 4], "-"), ("reference", ref[:, 2] * 1e6, ref[:, 3], "--"),
        ("Hertz, quasi-static", lmp[:, 2] * 1e6, hertz, ":")]))
    rows = _row("4 platen", "upper platen force, last 20 % mean [N]", float(np.mean(lmp[tail, 4])),
                float(np.mean(ref[tail, 3])), analytic, tol=0.03, ref_tol=1e-6)
    rows += _row("4 platen", "lower platen force, last 20 % mean [N]", float(np.mean(lmp[tail, 5])),
                 float(np.mean(ref[tail, 4])), analytic, tol=0.03, ref_tol=1e-6)
    return rows


# --------------------------------------------------------------------- 5. cluster
CLUSTER = AgglomerateParameters(radius=0.45e-3, r_large=0.16e-3, r_small=0.08e-3, core_mixing=0.7)


def cluster_run(steps: int = 3000, seed: int = 3, **sections):
    agg = generate_agglomerate(CLUSTER, seed)
    settings = _settings(**{**sections, "compression": {"speed": 2.0, **sections.get("compression", {})}})
    from wrapper.run.lammps.deck import render_deck

    meta = render_deck(agg, settings).meta
    return agg, run_both(agg, settings, steps=steps, sample_every=max(1, meta["sample_every"] // 4))


def case_cluster(plots: list | None = None) -> list[Row]:
    plots = [] if plots is None else plots
    agg, both = cluster_run()
    rows = _cluster_rows("5 cluster", agg, both, plots)
    # MUSEN's contact law taken literally: no twisting friction, tangential damping 0.94 of
    # the normal one (the contact settings the profile leaves at LAMMPS's, docs/musen.md).
    # (1e-3: with the reference keeping LAMMPS's twisting and damping the curves differ by 7e-3.)
    agg, both = cluster_run(contact={"twisting_model": "none", "tangential_damping": 0.94})
    return rows + _cluster_rows("5 cluster, no twisting friction, x_t 0.94", agg, both, plots, rms_tol=1e-3)


def _cluster_rows(case: str, agg, both, plots: list, max_step_lag: int = 0, rms_tol: float = 0.01) -> list[Row]:
    """Platen forces up to the first broken bond and the first broken bonds of both codes.

    ``max_step_lag``: how many steps later LAMMPS may break a bond; ``rms_tol``: the
    tolerance of the force curves' RMS difference relative to the peak."""
    lmp, ref = both.lammps_samples, both.reference_samples
    first = [b[0] for b in (both.lammps_broken[:1] + both.reference_broken[:1])]
    upto = min(first) if first else int(lmp[-1, 0])
    keep = lmp[:, 0] < upto
    peak = float(np.max(np.abs(lmp[keep, 4])))
    plots.append(Plot(f"{case} of {agg.n_particles} spheres (first break at step {upto})", "step",
                      "upper platen force [N]", [("LAMMPS", lmp[:, 0], lmp[:, 4], "-"),
                                                 ("reference", ref[:, 0], ref[:, 3], "--")]))
    rms_top = float(np.sqrt(np.mean((lmp[keep, 4] - ref[keep, 3]) ** 2))) / peak
    rms_bottom = float(np.sqrt(np.mean((lmp[keep, 5] - ref[keep, 4]) ** 2))) / peak
    rows = [
        Row(case, f"{agg.n_particles} spheres, {len(agg.bonds)} bonds, {int(lmp[-1, 0])} steps: "
            "upper force RMS difference / peak, up to the first break", peak, peak, None, rms_top, rms_tol),
        Row(case, "lower force RMS difference / peak, up to the first break", peak, peak, None, rms_bottom, rms_tol),
    ]
    n = min(5, len(both.lammps_broken), len(both.reference_broken))
    same = sorted(tuple(b[1:]) for b in both.lammps_broken[:n]) == sorted(tuple(b[1:]) for b in both.reference_broken[:n])
    rows.append(Row(case, f"first {n} broken bonds identical (pairs)", float(n), float(n), None,
                    0.0 if same and n > 0 else math.inf, 0.0))
    if n:
        lag = both.lammps_broken[0][0] - both.reference_broken[0][0]
        rows.append(Row(case, f"step of the first broken bond (LAMMPS up to {max_step_lag} later)",
                        both.lammps_broken[0][0], both.reference_broken[0][0], None,
                        0.0 if 0 <= lag <= max_step_lag else relative_error(both.reference_broken[0][0],
                                                                            both.lammps_broken[0][0]), 0.01))
    return rows


# --------------------------------------------------------------------- 8. MUSEN's bond, compiled
PLUGIN = SimulationSettings()  # the default: MUSEN's bond and rolling, compiled


def _plugin_settings(**sections) -> SimulationSettings:
    s = PLUGIN
    for name, values in sections.items():
        s = s.replace(name, **values)
    return s


def _plugin_bond(v=None, w=None, steps=600, dt=1e-8):
    """One bond of the compiled musen/elastic style and of the reference's MUSEN bond."""
    agg = hand_made([[-L0 / 2, 0, 0], [L0 / 2, 0, 0]], [R, R], [(0, 1)])
    settings = _plugin_settings(binder={"normal_strength": 5e6, "tangential_strength": 5e6},
                                contact={"friction": 0.0}, compression={**AWAY, "timestep": dt})
    return settings, run_both(agg, settings, steps=steps, dump_every=1, velocities=v, angular_velocities=w)


def _same_forces(case: str, both, tol: float = 1e-6) -> list[Row]:
    """Force and torque on both spheres in every step up to the first break, LAMMPS against
    the reference (max difference / max value), and the breakage step."""
    bl, br = _break_step(both.lammps_broken), _break_step(both.reference_broken)
    upto = min(b for b in (bl, br, len(both.lammps_frames.step)) if b is not None)
    rows = []
    for name in ("f", "torque"):
        lmp = getattr(both.lammps_frames, name)[:upto]
        ref = getattr(both.reference_frames, name)[:upto]
        scale = float(np.max(np.abs(lmp)))
        diff = float(np.max(np.abs(lmp - ref)))
        err = diff / scale if scale > 0 else diff  # (a mode that loads no torque: both exactly 0)
        unit = "N" if name == "f" else "N m"
        rows.append(Row(case, f"{'force' if name == 'f' else 'torque'} on both spheres, every step up to the "
                        f"first break: max difference / max [{unit}]", scale, scale, None, err, tol))
    if bl is None and br is None:
        rows.append(Row(case, f"no bond breaks in {len(both.lammps_frames.step) - 1} steps, in either", None, None,
                        None, 0.0, 0.0))
    else:
        rows.append(Row(case, "breakage step (the same in both)", bl, br, None,
                        math.inf if bl is None or br is None else float(abs(bl - br)), 0.0))
    return rows


def case_plugin_bond(plots: list | None = None) -> list[Row]:
    """MUSEN's elastic bond compiled into LAMMPS (bond_style musen/elastic) against the
    reference's MUSEN bond and against the beam stiffnesses, in each mode and combined."""
    plots = [] if plots is None else plots
    rows: list[Row] = []
    k = _coefficients(_plugin_settings(binder={"normal_strength": 5e6, "tangential_strength": 5e6}))
    dt = 1e-8

    settings, both = _plugin_bond(v=np.array([[-3.0, 0, 0], [3.0, 0, 0]]), steps=400)
    frames = both.lammps_frames
    strain = (frames.x[:, 1, 0] - frames.x[:, 0, 0] - L0) / L0
    bl = _break_step(both.lammps_broken)
    keep = slice(1, int(0.8 * bl))
    plots.append(Plot("8 MUSEN bond (compiled) pulled apart", "strain [%]", "bond force [N]", [
        ("LAMMPS musen/elastic", strain * 100, -frames.f[:, 1, 0], "-"),
        ("reference", (both.reference_frames.x[:, 1, 0] - both.reference_frames.x[:, 0, 0] - L0) / L0 * 100,
         -both.reference_frames.f[:, 1, 0], "--")]))
    rows += _row("8 MUSEN bond, tension", "force / strain = E A [N]", _slope(strain[keep], -frames.f[keep, 1, 0]),
                 None, k["EA"], tol=1e-6)
    rows += _row("8 MUSEN bond, tension", "strain at breakage (sigma / E)", strain[bl - 1], None,
                 settings.binder.normal_strength / settings.binder.youngs_modulus, tol=0.02)
    rows += _same_forces("8 MUSEN bond, tension", both)

    _, both = _plugin_bond(w=np.array([[2e4, 0, 0], [-2e4, 0, 0]]), steps=800)
    psi = _angle(both.lammps_frames, 0) * dt
    bl = _break_step(both.lammps_broken)
    keep = slice(1, int(0.8 * bl))
    rows += _row("8 MUSEN bond, twist", "torque / angle = G J / L0 [N m/rad]",
                 _slope(psi[keep], -both.lammps_frames.torque[keep, 0, 0]), None, k["kt"], tol=1e-3)
    rows += _same_forces("8 MUSEN bond, twist", both)

    _, both = _plugin_bond(w=np.array([[0, 1.5e4, 0], [0, -1.5e4, 0]]), steps=900)
    theta = _angle(both.lammps_frames, 1) * dt
    bl = _break_step(both.lammps_broken)
    keep = slice(1, int(0.5 * bl))
    rows += _row("8 MUSEN bond, bending", "torque / angle = E I / L0 [N m/rad]",
                 _slope(theta[keep], -both.lammps_frames.torque[keep, 0, 1]), None, k["kb"], tol=1e-3)
    rows += _same_forces("8 MUSEN bond, bending", both)

    _, both = _plugin_bond(v=np.array([[0, 1.0, 0], [0, -1.0, 0]]), steps=300)
    disp = both.lammps_frames.x[:, 1, 1] - both.lammps_frames.x[:, 0, 1]
    rows += _row("8 MUSEN bond, shear", "initial force / displacement = G A / L0 [N/m]",
                 abs(_slope(disp[1:20], both.lammps_frames.f[1:20, 1, 1])), None, k["ks"], tol=0.01)
    rows += _same_forces("8 MUSEN bond, shear", both)

    _, both = _plugin_bond(v=np.array([[-3.0, 0.5, 0], [3.0, -0.5, 0]]), w=np.array([[1e4, 3e3, 0], [-1e4, 0, 2e3]]),
                           steps=900)
    rows += _same_forces("8 MUSEN bond, tension + shear + twist + bending", both)

    # The cluster in the default profile (the compiled models), with MUSEN's contact law (no twisting
    # friction, tangential damping 0.94), where the reference's contacts follow LAMMPS's
    # to 1e-3 (case 5): the compiled bond and rolling against the reference's.
    agg, both = cluster_run(**{name: getattr(_plugin_settings(), name).to_dict() for name in ("binder",)},
                            contact={**PLUGIN.contact.to_dict(), "twisting_model": "none", "tangential_damping": 0.94})
    rows += _cluster_rows("8 MUSEN bond and rolling (compiled), cluster", agg, both, plots, rms_tol=1e-3)
    return rows


# --------------------------------------------------------------------- 9. impact
def _impact(agg, velocity: float, **sections):
    settings = SimulationSettings()
    for name, values in {"impact": {"velocity": velocity, "settle_time": 2e-6, "max_time": 4e-5,
                                    "sample_time": 2e-8}, **sections}.items():
        settings = settings.replace(name, **values)
    return settings, run_impact_both(agg, settings)


def _contact(both, samples, force_column):
    """(duration [s], peak force [N]) of the first contact with the target, and the rebound
    velocity [m/s] of sphere 0 at the end."""
    force = samples[:, force_column]
    touching = np.flatnonzero(force != 0)
    dt = both.meta["timestep"]
    duration = (samples[touching[-1], 0] - samples[touching[0], 0] + 1) * dt if len(touching) else math.nan
    return duration, float(force.max())


def case_impact(plots: list | None = None) -> list[Row]:
    """A sphere and a bonded pair thrown at the target (coreshell impact) against Hertz
    theory and the reference integrator."""
    plots = [] if plots is None else plots
    rows: list[Row] = []
    p, w = SimulationSettings().particles, SimulationSettings().wall
    e_star = 1 / ((1 - p.poisson_ratio**2) / p.youngs_modulus + (1 - w.poisson_ratio**2) / w.youngs_modulus)
    m = p.density * 4 / 3 * math.pi * R**3
    v = 2.0
    sphere = hand_made([[0.0, 0.0, 0.0]], [R])
    for e in (1.0, 0.5):
        _, both = _impact(sphere, v, contact={"restitution": e, "friction": 0.0})
        lmp, ref = both.lammps_samples, both.reference_samples
        (tl, fl), (tr, fr) = _contact(both, lmp, 2), _contact(both, ref, 2)
        vl, vr = both.lammps_frames.v[-1, 0, 2], both.reference_frames.v[-1, 0, 2]
        case = f"9 impact, one sphere, e = {e:g}"
        if e == 1.0:
            delta_max = (15 * m * v**2 / (16 * e_star * math.sqrt(R))) ** 0.4
            f_hertz = 4 / 3 * e_star * math.sqrt(R) * delta_max**1.5
            t_hertz = hertz_contact_time(m, 4 / 3 * e_star, R, v)
            rows += _row(case, f"contact duration at {v:g} m/s [s]", tl, tr, t_hertz, tol=0.01, ref_tol=1e-6)
            rows += _row(case, "peak force on the target [N]", fl, fr, f_hertz, tol=0.01, ref_tol=1e-6)
            dt = both.meta["timestep"]
            plots.append(Plot(f"9 sphere on the target at {v:g} m/s, e = 1", "time [us]", "target load [N]", [
                ("LAMMPS", lmp[:, 1] * 1e6, lmp[:, 2], "-"), ("reference", ref[:, 1] * 1e6, ref[:, 2], "--")]))
        rows += _row(case, "restitution (rebound / impact velocity)", vl / v, vr / v, e, tol=0.02, ref_tol=1e-6)
    # A bonded pair, one sphere above the other and off its axis, in the default model:
    # the lower sphere stops, the bond is stretched, bent and sheared until it breaks.
    pair = hand_made([[0.0, 0.0, -L0 / 2], [0.3 * L0, 0.0, L0 / 2]], [R, R], [(0, 1)])
    _, both = _impact(pair, 30.0, impact={"velocity": 30.0, "settle_time": 5e-6, "max_time": 6e-5,
                                          "sample_time": 2e-8},
                      binder={"normal_strength": 5e6, "tangential_strength": 5e6})
    lmp, ref = both.lammps_samples, both.reference_samples
    n = min(len(lmp), len(ref))
    peak = float(np.max(np.abs(lmp[:n, 2])))
    rms = float(np.sqrt(np.mean((lmp[:n, 2] - ref[:n, 2]) ** 2))) / peak
    rows.append(Row("9 impact, bonded pair (default model)", f"target load RMS difference / peak, {int(lmp[n - 1, 0])} "
                    "steps", peak, peak, None, rms, 1e-6))
    final_l, final_r = both.lammps_frames.v[-1], both.reference_frames.v[-1]
    rows.append(Row("9 impact, bonded pair (default model)", "final velocities, max difference / impact velocity",
                    float(np.max(np.abs(final_l))), float(np.max(np.abs(final_r))), None,
                    float(np.max(np.abs(final_l - final_r))) / 30.0, 1e-6))
    rows.append(Row("9 impact, bonded pair (default model)", "the bond breaks, in the same step in both",
                    float(len(both.lammps_broken)), float(len(both.reference_broken)), None,
                    0.0 if both.lammps_broken == both.reference_broken and len(both.lammps_broken) == 1 else math.inf,
                    0.0))
    return rows


# --------------------------------------------------------------------- 10. MUSEN's contacts
def _musen_settings(**sections) -> SimulationSettings:
    """The default model (MUSEN's Hertz-Mindlin compiled) with some values changed."""
    s = SimulationSettings()
    for name, values in sections.items():
        s = s.replace(name, **values)
    return s


def _max_rel(a: np.ndarray, b: np.ndarray) -> float:
    scale = float(np.max(np.abs(a)))
    return float(np.max(np.abs(a - b))) / scale if scale > 0 else float(np.max(np.abs(b)))


def case_musen_contact(plots: list | None = None) -> list[Row]:
    """MUSEN's Hertz-Mindlin compiled (pair_style musen/hertz-mindlin, fix musen/wall)
    against Hertz, Mindlin and rolling-resistance theory and against the reference's
    MUSEN law (reference.musen_contact, written from MUSEN's source independently)."""
    plots = [] if plots is None else plots
    rows: list[Row] = []
    p, w = SimulationSettings().particles, SimulationSettings().wall
    m = p.density * 4 / 3 * math.pi * R**3
    inertia = 0.4 * m * R**2
    estar_pp = p.youngs_modulus / (2 * (1 - p.poisson_ratio**2))
    estar_pw = 1 / ((1 - p.poisson_ratio**2) / p.youngs_modulus + (1 - w.poisson_ratio**2) / w.youngs_modulus)
    case = "10 MUSEN contact"

    # a) Head on, two spheres at 1 m/s relative: Hertz's time and force (e = 1), MUSEN's e.
    dt, speed = 2e-9, 0.5
    agg = hand_made([[-R - 2e-7, 0, 0], [R + 2e-7, 0, 0]], [R, R])
    for e in (1.0, 0.5):
        settings = _musen_settings(contact={"restitution": e, "friction": 0.0},
                                   compression={**AWAY, "timestep": dt})
        both = run_both(agg, settings, steps=2500, dump_every=1,
                        velocities=np.array([[speed, 0, 0], [-speed, 0, 0]]))
        lf, rf = both.lammps_frames, both.reference_frames
        touching = np.flatnonzero(np.abs(lf.f[:, 0, 0]) > 0)
        t_c = (touching[-1] - touching[0] + 1) * dt
        rebound = -(lf.v[-1, 0, 0] - lf.v[-1, 1, 0]) / (2 * speed)
        if e == 1.0:
            t_hertz = hertz_contact_time(m / 2, 4 / 3 * estar_pp, R / 2, 2 * speed)
            delta = (15 * (m / 2) * (2 * speed) ** 2 / (16 * estar_pp * math.sqrt(R / 2))) ** 0.4
            f_hertz = 4 / 3 * estar_pp * math.sqrt(R / 2) * delta**1.5
            rows += _row(case, "two spheres head on: contact time, e = 1 [s]", t_c, t_c, t_hertz, tol=0.01)
            rows += _row(case, "two spheres head on: peak force, e = 1 [N]", float(np.abs(lf.f[:, 0, 0]).max()),
                         float(np.abs(rf.f[:, 0, 0]).max()), f_hertz, tol=1e-3)
            plots.append(Plot("10 MUSEN contact: two spheres head on, e = 1", "time [us]", "force on sphere 1 [N]", [
                ("LAMMPS", lf.step * dt * 1e6, -lf.f[:, 0, 0], "-"), ("reference", rf.step * dt * 1e6, -rf.f[:, 0, 0], "--")]))
        rows += _row(case, f"two spheres head on: restitution, e = {e:g}", rebound, rebound, e, tol=1e-3)
        rows.append(Row(case, f"two spheres head on, e = {e:g}: forces in every step, LAMMPS vs reference",
                        float(np.abs(lf.f).max()), float(np.abs(rf.f).max()), None, _max_rel(lf.f, rf.f), 1e-12))

    # b) A sphere thrown at the target 60 degrees from its normal, mu_s = 0.2, e = 1: it
    # slides throughout (v_t/v_n = 1.7 > 3.5 mu_s): the tangential impulse is mu_s times
    # the normal one and the spin it gives is that impulse times r over I.
    mu = 0.2
    sphere = hand_made([[0.0, 0.0, 0.0]], [R])
    settings = _musen_settings(contact={"restitution": 1.0, "friction": mu, "rolling_friction": 0.0},
                               impact={"velocity": 2.0, "angle": 60.0, "settle_time": 2e-6, "max_time": 4e-5,
                                       "sample_time": 2e-8})
    both = run_impact_both(sphere, settings)
    lf, rf = both.lammps_frames, both.reference_frames
    v0 = lf.v[0, 0]
    dv = lf.v[-1, 0] - v0
    tangential = math.hypot(dv[0], dv[1])
    rows += _row(case, "oblique impact, sliding: tangential / normal impulse", tangential / dv[2],
                 math.hypot(*(rf.v[-1, 0, :2] - rf.v[0, 0, :2])) / (rf.v[-1, 0, 2] - rf.v[0, 0, 2]), mu, tol=2e-3)
    spin = float(np.linalg.norm(lf.omega[-1, 0]))
    rows += _row(case, "oblique impact, sliding: spin after [1/s]", spin, float(np.linalg.norm(rf.omega[-1, 0])),
                 m * tangential * R / inertia, tol=2e-3)
    rows.append(Row(case, "oblique impact: velocities and spins in every frame, LAMMPS vs reference",
                    float(np.abs(lf.v).max()), float(np.abs(rf.v).max()), None,
                    max(_max_rel(lf.v, rf.v), _max_rel(lf.omega, rf.omega)), 1e-12))

    # c) A sphere between the platens, spinning about their normal, pressed as the upper
    # one comes down (e = 1: no damping): no tangential force, only MUSEN's rolling torque
    # mu_r |F_el| r at each platen, so omega_z falls by mu_r (F_top + F_bottom) r dt / I in each step.
    mur, w0, steps = 0.05, 2000.0, 3000
    settings = _musen_settings(contact={"restitution": 1.0, "rolling_friction": mur},
                               compression={"speed": 0.5, "timestep": 2e-9})
    both = run_both(sphere, settings, steps=steps, sample_every=1, dump_every=1,
                    angular_velocities=np.array([[0.0, 0.0, w0]]))
    lf, rf = both.lammps_frames, both.reference_frames
    load = both.lammps_samples[:, 4] + both.lammps_samples[:, 5]  # both platens' loads (elastic: e = 1)
    spinning = lf.omega[:, 0, 2] > 0
    k = int(np.flatnonzero(spinning)[-1])
    # velocity Verlet: omega(n+1) = omega(n) - (T(n) + T(n+1)) dt / (2 I), T = mu_r r (F_top + F_bottom)
    torque = mur * R * load[:k + 1]
    predicted = w0 - np.cumsum(0.5 * (torque[:-1] + torque[1:]) * settings.compression.timestep / inertia)
    rows.append(Row(case, "sphere between the platens: spin against mu_r rolling theory, max error / w0",
                    float(lf.omega[k, 0, 2]), float(rf.omega[k, 0, 2]), float(predicted[-1]),
                    float(np.max(np.abs(lf.omega[1:k + 1, 0, 2] - predicted))) / w0, 1e-9))
    rows.append(Row(case, "sphere between the platens: forces and torques in every step, LAMMPS vs reference",
                    float(np.abs(lf.torque).max()), float(np.abs(rf.torque).max()), None,
                    max(_max_rel(lf.f, rf.f), _max_rel(lf.torque, rf.torque)), 1e-12))
    plots.append(Plot("10 MUSEN contact: a spinning sphere between the platens", "step", "omega_z [1/s]", [
        ("LAMMPS", lf.step, lf.omega[:, 0, 2], "-"), ("reference", rf.step, rf.omega[:, 0, 2], "--"),
        ("mu_r theory", np.arange(1, k + 1), predicted, ":")]))

    # d) A bonded cluster of 62 spheres compressed: both codes step by step to round-off
    # over the first 50 steps (later MUSEN's model amplifies round-off: its rolling torque
    # at the platens flips with the spin; docs/validation.md).
    agg = generate_agglomerate(CLUSTER, 3)
    both = run_both(agg, _musen_settings(compression={"speed": 2.0}), steps=50, sample_every=1, dump_every=1)
    lf, rf = both.lammps_frames, both.reference_frames
    rows.append(Row(case, f"cluster of {agg.n_particles} spheres, {len(agg.bonds)} bonds, 50 steps: forces and "
                    "torques, LAMMPS vs reference", float(np.abs(lf.f).max()), float(np.abs(rf.f).max()), None,
                    max(_max_rel(lf.f, rf.f), _max_rel(lf.torque, rf.torque)), 1e-12))
    return rows


# --------------------------------------------------------------------- 6. energy
def case_energy(plots: list | None = None, steps: int = 3000) -> list[Row]:
    plots = [] if plots is None else plots
    agg = generate_agglomerate(CLUSTER, 3)
    settings = _settings(contact={"restitution": 1.0, "friction": 0.0, "rolling_friction": 0.0},
                         binder={"damping_ratio": 0.0})
    s = settings.to_dict()
    pair, wall = reference.contact_models(s, float(agg.radii.min()))
    full = reference.bond_coefficients(agg.radii, agg.bonds, agg.bond_radii, agg.bond_lengths, s)
    zero = np.zeros_like(full.kr)
    big = np.full_like(full.kr, 1e30)
    # Normal springs only: their energy 0.5 Kr (r - r0)^2 is exact; no damping, no breakage.
    coeffs = reference.BondCoefficients(kr=full.kr, ks=zero, kt=zero, kb=zero, fcr=big, fcs=big, tct=big, tcb=big,
                                        gn=zero, gs=zero, gr=zero, gt=zero)
    rng = np.random.default_rng(0)
    from wrapper.deck.physics import rayleigh_timestep

    dt = 0.2 * rayleigh_timestep(float(agg.radii.min()), settings.particles)
    sim = reference.Simulation(agg.positions, agg.radii, agg.bonds, coeffs, pair, wall, settings.particles.density, dt,
                               platens=False, velocities=rng.normal(0, 0.2, (agg.n_particles, 3)),
                               angular_velocities=rng.normal(0, 2e3, (agg.n_particles, 3)))
    energy = []
    sim.run(steps, sample_every=steps + 1,
            callback=lambda s: energy.append(s.kinetic_energy() + s.contact_energy() + s.bond_normal_energy())
            if s.step % 10 == 0 else None)
    e = np.array(energy)
    drift = float(np.max(np.abs(e - e[0])) / e[0])
    plots.append(Plot("6 energy of the reference without damping", "step", "(E - E0) / E0",
                      [("reference", np.arange(1, len(e) + 1) * 10, (e - e[0]) / e[0], "-")]))
    return [Row("6 energy", f"reference only, {agg.n_particles} spheres, no damping or friction, {steps} steps: "
                "max |E - E0| / E0", None, drift, None, drift, 1e-3)]


CASES = {
    "collision": case_collision,
    "tension": case_bond_tension,
    "modes": case_bond_modes,
    "platen": case_platen,
    "cluster": case_cluster,
    "energy": case_energy,
    "plugin": case_plugin_bond,
    "impact": case_impact,
    "contact": case_musen_contact,
}
