"""reference/'s MUSEN Hertz-Mindlin contact law (reference.musen_contact and
Simulation(..., contact="musen")) against hand-computed single evaluations, Hertz's impact
theory, rigid-body impulse-momentum, the analytic deceleration by rolling resistance and
energy balances."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

import reference
from reference import MusenInteraction, Simulation, musen_plane_contacts, musen_pp_forces, musen_pw_forces

E_P, NU_P = 6e10, 0.21  # glass [Pa, -]
E_W, NU_W = 2.1e11, 0.3  # steel [Pa, -]
RHO = 2500.0  # [kg/m^3]
R = 5e-4  # [m]
N0 = np.array([1.0, 2.0, -0.5]) / math.sqrt(5.25)  # a generic direction
# Hertz's contact time is 2 I delta_max/v with I = int_0^1 (1 - s^(5/2))^(-1/2) ds = (2/5) B(2/5, 1/2).
HERTZ_TIME = 2 * 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)  # 2.9432


def mass(r: float) -> float:
    return RHO * 4.0 / 3.0 * math.pi * r**3


def hertz(m_eq: float, r_eq: float, e_star: float, v: float) -> tuple[float, float, float]:
    """Hertz's elastic impact at normal speed v: (delta_max [m], contact time [s], peak force [N])."""
    delta = (15.0 * m_eq * v * v / (16.0 * e_star * math.sqrt(r_eq))) ** 0.4
    return delta, HERTZ_TIME * delta / v, 4.0 / 3.0 * e_star * math.sqrt(r_eq) * delta**1.5


def pp_props(e: float = 1.0, mu: float = 0.3, mu_r: float = 0.0) -> MusenInteraction:
    return MusenInteraction.from_materials(E_P, NU_P, E_P, NU_P, e, mu, mu_r)


def pw_props(e: float = 1.0, mu: float = 0.3, mu_r: float = 0.0) -> MusenInteraction:
    return MusenInteraction.from_materials(E_W, NU_W, E_P, NU_P, e, mu, mu_r)


def no_bonds():
    return reference.musen_bond_coefficients(np.empty(0), np.empty(0), {})


def crossing(values: np.ndarray, index: int, rising: bool) -> float:
    """The fractional sample index where ``values`` crosses 0 next to ``index`` (linear)."""
    if rising:
        return index - values[index] / (values[index] - values[index - 1])
    return index + values[index] / (values[index] - values[index + 1])


# ---------------------------------------------------------------------------- interaction properties
def test_interaction_properties_are_musens_formulas():
    p = MusenInteraction.from_materials(2e11, 0.3, 6e10, 0.2, 0.5, 0.4, 0.02)
    g1, g2 = 2e11 / 2.6, 6e10 / 2.4
    assert p.youngs_modulus == pytest.approx(1 / (0.91 / 2e11 + 0.96 / 6e10), rel=1e-15)
    assert p.shear_modulus == pytest.approx(1 / (1.7 / g1 + 1.8 / g2), rel=1e-15)
    assert p.alpha == pytest.approx(-0.2154537619662468, rel=1e-15)  # ln 0.5/sqrt(pi^2 + ln^2 0.5)
    assert (p.sliding_friction, p.rolling_friction, p.restitution) == (0.4, 0.02, 0.5)
    assert pp_props(1.0).alpha == 0.0
    # Equal materials: E* = E/(2 (1 - nu^2)), G* = E/(4 (2 - nu)(1 + nu)), as LAMMPS's.
    same = pp_props()
    assert same.youngs_modulus == pytest.approx(E_P / (2 * (1 - NU_P**2)), rel=1e-14)
    assert same.shear_modulus == pytest.approx(E_P / (4 * (2 - NU_P) * (1 + NU_P)), rel=1e-14)
    with pytest.raises(dataclasses.FrozenInstanceError):
        same.alpha = 1.0
    for bad in (0.0, 1.5, -0.1):
        with pytest.raises(ValueError, match="restitution"):
            MusenInteraction(1e9, 1e9, bad, 0.3, 0.0)
    with pytest.raises(ValueError):
        MusenInteraction(1e9, 1e9, 0.5, -0.3, 0.0)


def test_interactions_from_settings():
    pair, wall = reference.musen_interactions({"contact": {"restitution": 0.6, "friction": 0.4,
                                                           "rolling_friction": 0.02}})
    assert pair == MusenInteraction.from_materials(E_P, NU_P, E_P, NU_P, 0.6, 0.4, 0.02)
    assert wall == MusenInteraction.from_materials(E_W, NU_W, E_P, NU_P, 0.6, 0.4, 0.02)


# ---------------------------------------------------------------------------- hand-computed evaluations
# E* = 1e9 Pa, G* = 4e8 Pa, e = 0.5 (alpha = ln 0.5/sqrt(pi^2 + ln^2 0.5) = -0.2154537619662468),
# mu_s = 0.5, mu_r = 0.1, dt = 1e-7 s; c = 2 sqrt(5/6) = 1.8257418583505537.
# Two spheres of r = 1 mm: src at the origin, dst at (0, 0, 1.98 mm): n = +z, delta = 2e-5 m,
# R* = 5e-4 m, a = sqrt(R* delta) = 1e-4 m, m* = 5e-6 kg (given).
# v_src = (0.01, 0, 0.05), w_src = (0, 100, 0); v_dst = (0, 0, -0.05), w_dst = (0, 0, 50).
# rc1 = (0, 0, 0.99e-3), rc2 = -rc1: w_src x rc1 = (0.099, 0, 0), w_dst x rc2 = 0, so
# v_rel = (0, 0, -0.05) - (0.109, 0, 0.05) = (-0.109, 0, -0.1): v_n = -0.1 (approaching),
# v_t = (-0.109, 0, 0).
# Kn = 2 E* a = 2e5 N/m; Fc = -delta Kn 2/3 = -2.6666666666666665 N;
# Fd = -c alpha v_n sqrt(Kn m*) = -0.03933629517608733 N (sqrt(Kn m*) = 1): both push src to -z.
# Stored u = (1e-7, 0, 2e-8): projected (1e-7, 0, 0), rescaled to |u| = 1.019803902718557e-7,
# u_trial = (1.019803902718557e-7 - 0.109e-7, 0, 0) = (9.10803902718557e-8, 0, 0).
# Kt = 8 G* a = 3.2e5 N/m: shear Kt u = (0.029145724886993827, 0, 0), damping
# -c alpha sqrt(Kt m*) v_t = (-0.054235037336540746, 0, 0); |shear| < mu_s |Fc + Fd| = 1.353:
# sticking, F_t = (-0.02508931244954692, 0, 0): src, moving +x relative to dst at the contact
# point, is held back.
# n x F_t = (0, F_tx, 0); rolling -mu_r |Fc| r w/|w| = -2.6666666666666667e-4 N m along each spin.
PP_HAND = dict(contact_vector=[[0.0, 0.0, 1.98e-3]], overlap=[2e-5], radius_src=[1e-3], radius_dst=[1e-3],
               v_src=[[0.01, 0.0, 0.05]], v_dst=[[0.0, 0.0, -0.05]], omega_src=[[0.0, 100.0, 0.0]],
               omega_dst=[[0.0, 0.0, 50.0]], equiv_radius=[5e-4], equiv_mass=[5e-6],
               tang_overlap=[[1e-7, 0.0, 2e-8]], dt=1e-7)


def test_hand_computed_pair_contact():
    res = musen_pp_forces(**PP_HAND, props=MusenInteraction(1e9, 4e8, 0.5, 0.5, 0.1))
    assert not res.sliding[0]
    np.testing.assert_allclose(res.normal_elastic, [-2.6666666666666665], rtol=1e-14)
    np.testing.assert_allclose(res.normal_damping, [-0.03933629517608733], rtol=1e-13)
    np.testing.assert_allclose(res.force, [[-0.02508931244954692, 0.0, -2.7060029618427537]], rtol=1e-12,
                               atol=1e-20)
    np.testing.assert_allclose(res.tang_overlap, [[9.10803902718557e-8, 0.0, 0.0]], rtol=1e-13, atol=1e-25)
    np.testing.assert_allclose(res.moment_1, [[0.0, -2.917559791162136e-4, 0.0]], rtol=1e-12, atol=1e-20)
    np.testing.assert_allclose(res.moment_2, [[0.0, -2.508931244954692e-05, -2.6666666666666667e-4]],
                               rtol=1e-12, atol=1e-20)
    # Energies: (2/5)|Fc| delta + (1/2) Kt |u|^2; Fd v_n dt; F_t,d . v_t dt; mu_r |Fc| (r1|w1| + r2|w2|) dt.
    np.testing.assert_allclose(res.elastic_energy, [2.1334660635332066e-05], rtol=1e-13)
    np.testing.assert_allclose(res.normal_damping_loss, [3.933629517608734e-10], rtol=1e-13)
    np.testing.assert_allclose(res.tangential_damping_loss, [5.911619069682941e-10], rtol=1e-13)
    np.testing.assert_allclose(res.rolling_loss, [4e-09], rtol=1e-13)
    assert res.sliding_loss[0] == 0.0


def test_hand_computed_pair_contact_sliding():
    # mu_s = 0.01: mu_s |Fc + Fd| = 0.027060029618427538 < |Kt u_trial| = 0.0291457: sliding, the
    # force is the shear force scaled to the cap, without damping (it points the other way
    # than the sticking force above), and u = F_t/Kt = 8.456259255758606e-08 m.
    res = musen_pp_forces(**PP_HAND, props=MusenInteraction(1e9, 4e8, 0.5, 0.01, 0.1))
    assert res.sliding[0]
    np.testing.assert_allclose(res.tang_force, [[0.027060029618427538, 0.0, 0.0]], rtol=1e-13, atol=1e-25)
    np.testing.assert_allclose(res.tang_overlap, [[8.456259255758606e-08, 0.0, 0.0]], rtol=1e-13, atol=1e-25)
    np.testing.assert_allclose(res.tang_overlap_trial, [[9.10803902718557e-8, 0.0, 0.0]], rtol=1e-13, atol=1e-25)
    np.testing.assert_allclose(res.sliding_loss, [1.76371799195056e-10], rtol=1e-9)  # |F_t| |u_tr - u|
    np.testing.assert_allclose(res.elastic_energy, [2.1334477466462946e-05], rtol=1e-13)
    assert res.tangential_damping_loss[0] == 0.0
    np.testing.assert_array_equal(res.tang_damping_force, [[0.0, 0.0, 0.0]])


def test_hand_computed_wall_contact():
    # E* = 2e9 Pa, G* = 5e8 Pa, e = 0.5, mu_s = 0.5, mu_r = 0.1, dt = 1e-7 s. A sphere of
    # r = 1 mm, m = 1e-5 kg (given) at (2, 3, 0.99) mm over the plane z = 0 (normal +z) that
    # moves at (0, 0, 0.01) m/s: contact point (2, 3, 0) mm, rc = (0, 0, 0.99e-3) m,
    # delta = 1e-5 m, a = sqrt(r delta) = 1e-4 m.
    # v = (0.02, 0, -0.1), w = (0, 10, 0): (n_rc x w) r = (-0.01, 0, 0), v_rel = (0.01, 0, -0.11):
    # v_n = -0.11 (approaching), v_t = (0.01, 0, 0).
    # Kn = 2 E* a = 4e5 N/m, Fc = 2/3 delta Kn = 2.6666666666666665 N, Fd = c alpha v_n sqrt(Kn m)
    # = 0.08653984938739213 N (sqrt(Kn m) = 2): both push the sphere to +z.
    # Stored u = (0, 5e-8, 0) (in the plane: kept), u_trial = u + v_t dt = (1e-9, 5e-8, 0).
    # Kt = 8 G* a = 4e5 N/m, shear -Kt u = (-4e-4, -0.02, 0), damping c alpha sqrt(Kt m) v_t =
    # (-0.007867259035217467, 0, 0); sticking: F_t = (-0.008267259035217465, -0.02, 0).
    # Moment (n x F_t)(-r) = (F_ty r, -F_tx r, 0) = (-2e-5, 8.267259e-6, 0) plus rolling
    # (0, -mu_r Fc r, 0) = (0, -2.6666667e-4, 0).
    x = np.array([[2e-3, 3e-3, 0.99e-3]])
    point, touching = musen_plane_contacts(x, [1e-3], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    assert touching[0]
    np.testing.assert_array_equal(point, [[2e-3, 3e-3, 0.0]])
    res = musen_pw_forces(x, point, [1e-3], [1e-5], [[0.02, 0.0, -0.1]], [[0.0, 10.0, 0.0]], [0.0, 0.0, 0.01],
                          [0.0, 0.0, 1.0], [[0.0, 5e-8, 0.0]], MusenInteraction(2e9, 5e8, 0.5, 0.5, 0.1), 1e-7)
    assert not res.sliding[0]
    np.testing.assert_allclose(res.overlap, [1e-5], rtol=1e-10)
    np.testing.assert_allclose(res.normal_elastic, [2.6666666666666665], rtol=1e-10)
    np.testing.assert_allclose(res.force, [[-0.008267259035217465, -0.02, 2.7532065160540586]], rtol=1e-10)
    np.testing.assert_allclose(res.tang_overlap, [[1e-9, 5e-8, 0.0]], rtol=1e-12, atol=1e-25)
    np.testing.assert_allclose(res.moment_1, [[-2e-5, -2.583994076314492e-4, 0.0]], rtol=1e-10, atol=1e-20)
    np.testing.assert_array_equal(res.moment_2, np.zeros((1, 3)))
    # Energies: (2/5) Fc delta + (1/2) Kt |u|^2; -Fd v_n dt; -F_t,d . v_t dt; mu_r Fc r |w| dt.
    np.testing.assert_allclose(res.elastic_energy, [1.0667166866666667e-05], rtol=1e-10)
    np.testing.assert_allclose(res.normal_damping_loss, [9.519383432613136e-10], rtol=1e-10)
    np.testing.assert_allclose(res.tangential_damping_loss, [7.867259035217465e-12], rtol=1e-10)
    np.testing.assert_allclose(res.rolling_loss, [2.666666666666667e-10], rtol=1e-10)


def test_stored_overlap_is_rotated_into_the_contact_plane_and_keeps_its_length():
    # A stored overlap along the new normal has no significant projection: it is dropped to
    # its (insignificant) projection, not rescaled; a tilted one keeps its length.
    props = MusenInteraction(1e9, 4e8, 1.0, 1e6, 0.0)
    args = dict(contact_vector=[[0.0, 0.0, 1.99e-3]] * 2, overlap=[1e-5] * 2, radius_src=[1e-3] * 2,
                radius_dst=[1e-3] * 2, v_src=np.zeros((2, 3)), v_dst=np.zeros((2, 3)), omega_src=np.zeros((2, 3)),
                omega_dst=np.zeros((2, 3)), equiv_radius=[5e-4] * 2, equiv_mass=[1e-5] * 2, props=props, dt=1e-7)
    res = musen_pp_forces(**args, tang_overlap=[[0.0, 0.0, 3e-8], [3e-8, 0.0, 4e-8]])
    np.testing.assert_array_equal(res.tang_overlap[0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(res.tang_overlap[1], [5e-8, 0.0, 0.0], rtol=1e-15)
    # A setup evaluation (increment=False) uses and keeps the stored overlap as it is.
    res = musen_pp_forces(**args, tang_overlap=[[0.0, 0.0, 3e-8], [3e-8, 0.0, 4e-8]], increment=False)
    np.testing.assert_array_equal(res.tang_overlap, [[0.0, 0.0, 3e-8], [3e-8, 0.0, 4e-8]])
    assert res.normal_damping_loss.tolist() == [0.0, 0.0]


def test_rolling_torque_needs_a_significant_spin():
    props = MusenInteraction(1e9, 4e8, 1.0, 0.3, 0.2)
    x = np.array([[0.0, 0.0, 0.99e-3]] * 3)
    omega = np.array([[0.0, 1e-101, -1e-101], [0.0, 0.0, 2e-100], [3.0, 0.0, 4.0]])
    point, _ = musen_plane_contacts(x, [1e-3] * 3, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    res = musen_pw_forces(x, point, [1e-3] * 3, [1e-5] * 3, np.zeros((3, 3)), omega, [0.0, 0.0, 0.0],
                          [0.0, 0.0, 1.0], np.zeros((3, 3)), props, 1e-7)
    fc = res.normal_elastic
    np.testing.assert_array_equal(res.rolling_torque_1[0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(res.rolling_torque_1[1], [0.0, 0.0, -0.2 * fc[1] * 1e-3], rtol=1e-15)
    np.testing.assert_allclose(res.rolling_torque_1[2], [-0.2 * fc[2] * 1e-3 * 0.6, 0.0, -0.2 * fc[2] * 1e-3 * 0.8],
                               rtol=1e-14)


# ---------------------------------------------------------------------------- head-on impacts
def run_through_contact(sim: Simulation, touching, chunk: int, callback) -> None:
    """Run ``sim`` in chunks until a contact (``touching(sim)``) has begun and ended."""
    began = False
    for _ in range(100):
        sim.run(chunk, callback=callback)
        began = began or touching(sim)
        if began and not touching(sim):
            sim.run(10, callback=callback)
            return
    raise AssertionError("the contact did not end")


@functools.cache
def pair_collision(e: float, v: float = 0.2, steps_per_contact: int = 2000, mu_r: float = 0.0):
    """Two spheres (0.5 and 0.3 mm) meeting head-on along N0 at relative speed v; returns the
    simulation after the contact, the Hertz values and per-step overlap, force, energies."""
    r1, r2 = R, 0.6 * R
    m1, m2 = mass(r1), mass(r2)
    props = pp_props(e, mu_r=mu_r)
    delta, tc, fmax = hertz(m1 * m2 / (m1 + m2), r1 * r2 / (r1 + r2), props.youngs_modulus, v)
    dt = tc / steps_per_contact
    x = [[0.0, 0.0, 0.0], list((r1 + r2 + 1.7 * v * dt) * N0)]
    vel = [list(m2 / (m1 + m2) * v * N0), list(-m1 / (m1 + m2) * v * N0)]
    sim = Simulation(x, [r1, r2], np.empty((0, 2)), no_bonds(), props, props, RHO, dt, platens=False,
                     velocities=vel, bond_model="musen", contact="musen")
    rows = []

    def watch(s: Simulation) -> None:
        rows.append((r1 + r2 - np.linalg.norm(s.x[1] - s.x[0]), np.dot(s.f[0], N0), s.kinetic_energy(),
                     s.elastic_contact_energy(), s.dissipation.total))

    run_through_contact(sim, lambda s: np.linalg.norm(s.x[1] - s.x[0]) < r1 + r2, steps_per_contact // 4, watch)
    return sim, (delta, tc, fmax), np.array(rows)


def contact_time(overlap: np.ndarray, dt: float) -> float:
    inside = np.flatnonzero(overlap > 0)
    assert inside[-1] < len(overlap) - 1 and np.all(np.diff(inside) == 1)  # one contact, ended
    return (crossing(overlap, inside[-1], False) - crossing(overlap, inside[0], True)) * dt


def test_elastic_pair_impact_is_hertzs():
    sim, (delta, tc, fmax), rows = pair_collision(1.0)
    dt = sim.dt
    overlap, force, kinetic, elastic = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
    # Contact time and peak force: seen 1.3e-7 and 8e-8 with 2000 steps per contact (the
    # start and end interpolated linearly between steps).
    assert contact_time(overlap, dt) == pytest.approx(tc, rel=2e-6)
    assert overlap.max() == pytest.approx(delta, rel=1e-6)
    assert -force.min() == pytest.approx(fmax, rel=1e-6)  # pushes sphere 0 back along -N0
    v_rel = np.dot(sim.v[1] - sim.v[0], N0)
    assert v_rel == pytest.approx(0.2, rel=1e-7)  # e = 1: full rebound
    # Energy: velocity Verlet keeps kinetic + elastic within O((pi dt/t_c)^2) = 2.5e-6 of the
    # start during the contact (3.7e-7 seen) and returns to it after.
    e0 = kinetic[0]
    assert np.abs(kinetic + elastic - e0).max() < 2.5e-6 * e0
    assert abs(kinetic[-1] - e0) < 1e-7 * e0
    assert sim.dissipation.total == 0.0
    momentum = sim.mass[:, None] * sim.v
    assert np.linalg.norm(momentum.sum(axis=0)) < 1e-12 * np.linalg.norm(momentum[0])


@functools.cache
def wall_collision(e: float, v: float = 0.2, steps_per_contact: int = 2000, top: bool = False):
    """A 0.5 mm sphere hitting the lower platen at speed v, or at rest hit by the upper one
    moving down at v; returns the simulation, Hertz's values and per-step rows."""
    props = pw_props(e)
    delta, tc, fmax = hertz(mass(R), R, props.youngs_modulus, v)
    dt = tc / steps_per_contact
    if top:
        z_top = 1e-3 + R + 1.7 * v * dt
        sim = Simulation([[1e-4, -2e-4, 1e-3]], [R], np.empty((0, 2)), no_bonds(), pp_props(), props, RHO, dt,
                         0.0, z_top, v, bond_model="musen", contact="musen")
    else:
        z_top = 1.0
        sim = Simulation([[1e-4, -2e-4, R + 1.7 * v * dt]], [R], np.empty((0, 2)), no_bonds(), pp_props(), props,
                         RHO, dt, 0.0, z_top, velocities=[[0.0, 0.0, -v]], bond_model="musen", contact="musen")
    rows = []

    def watch(s: Simulation) -> None:
        plane = z_top - v * s.step * s.dt if top else 0.0
        gap = plane - s.x[0, 2] if top else s.x[0, 2] - plane
        rows.append((R - gap, s.force_top if top else s.force_bottom, s.kinetic_energy(), s.elastic_contact_energy(),
                     s.dissipation.total))

    run_through_contact(sim, lambda s: rows[-1][0] > 0, steps_per_contact // 4, watch)
    return sim, (delta, tc, fmax), np.array(rows)


def test_elastic_wall_impact_is_hertzs():
    sim, (delta, tc, fmax), rows = wall_collision(1.0)
    overlap, force, kinetic, elastic = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
    assert contact_time(overlap, sim.dt) == pytest.approx(tc, rel=2e-6)
    assert overlap.max() == pytest.approx(delta, rel=1e-6)
    assert force.max() == pytest.approx(fmax, rel=1e-6)
    assert sim.v[0, 2] == pytest.approx(0.2, rel=1e-7)
    np.testing.assert_array_equal(sim.v[0, :2], [0.0, 0.0])
    e0 = kinetic[0]
    assert np.abs(kinetic + elastic - e0).max() < 2.5e-6 * e0
    assert force.min() == 0.0 and rows[:, 4].max() == 0.0


# MUSEN's damping 2 sqrt(5/6) alpha sqrt(Kn m*) v_n (Kn = 2 E* sqrt(R* delta)) gives the
# restitution it is built for: with 2000 steps per (elastic) contact time the rebound speed
# over the impact speed was 0.90000, 0.49993 and 0.09988 for e = 0.9, 0.5 and 0.1 (pair), and
# it converges to e at first order in dt (e = 0.3: 0.299919, 0.299974, 0.299987 at 2000,
# 8000, 16000 steps per contact): the law itself gives e to better than 1e-5. The same holds
# at a tenth and at ten times the speed (the damping scales with delta^(1/4), Tsuji's: e is
# speed-independent).
def hertz_peak(e: float) -> float:
    return pair_collision(e)[1][2]


@pytest.mark.parametrize("e", [0.9, 0.5, 0.1])
def test_damped_pair_impact_gives_the_restitution_coefficient(e):
    sim, _, rows = pair_collision(e)
    v_rel = np.dot(sim.v[1] - sim.v[0], N0)
    assert v_rel / 0.2 == pytest.approx(e, abs=1.5e-4)
    assert rows[-1, 3] == 0.0 and rows[-1, 0] < 0  # apart
    # The damped normal force turns attractive before the spheres part (nothing clips it): up
    # to 2 %, 10 % and 8 % of Hertz's peak force for e = 0.9, 0.5, 0.1.
    assert rows[:, 1].max() > 0.01 * hertz_peak(e)


def test_restitution_does_not_depend_on_the_impact_speed():
    slow, _, _ = pair_collision(0.5, v=0.02)
    fast, _, _ = pair_collision(0.5, v=2.0)
    e_slow = np.dot(slow.v[1] - slow.v[0], N0) / 0.02
    e_fast = np.dot(fast.v[1] - fast.v[0], N0) / 2.0
    # dt scales with t_c, so the two discrete impacts are similar too: equal to round-off.
    assert e_slow == pytest.approx(e_fast, abs=1e-9)


@pytest.mark.parametrize("top", [False, True])
def test_damped_wall_impact_gives_the_restitution_coefficient(top):
    sim, _, rows = wall_collision(0.5, top=top)
    # Lower platen: v_z goes from -0.2 to +e 0.2. Upper platen moving at -0.2 m/s onto a
    # sphere at rest: relative to the platen the sphere comes at +0.2 and leaves at -e 0.2,
    # so it ends at -(1 + e) 0.2 m/s.
    rebound = sim.v[0, 2] / 0.2 if not top else -(sim.v[0, 2] + 0.2) / 0.2
    assert rebound == pytest.approx(0.5, abs=1.5e-4)
    force = rows[:, 1]
    assert force.max() > 0 and force.min() < 0  # repulsive, then attractive at the end
    assert rows[-1, 3] == 0.0


# ---------------------------------------------------------------------------- energy of damped impacts
# The dissipation of a step is counted from that step's force evaluation (half-step
# velocities): its sum is a first-order estimate of the kinetic energy lost, exact as
# dt -> 0. With 2000 steps per contact time the imbalance was 9e-6 (e = 0.9), 2.3e-4 (0.5),
# 7.5e-4 (0.1) of the impact energy, i.e. up to 1.5 dt/t_c, and it halves with dt.
@pytest.mark.parametrize("e", [0.9, 0.5, 0.1])
def test_kinetic_energy_lost_in_a_head_on_impact_is_the_normal_damping(e):
    sim, (_, tc, _), rows = pair_collision(e)
    e0 = rows[0, 2]
    lost = e0 - sim.kinetic_energy()
    assert lost == pytest.approx((1 - e * e) * e0, rel=5e-4)
    imbalance = lost - sim.dissipation.normal_damping
    assert abs(imbalance) < 2 * sim.dt / tc * e0
    # (The tangential relative velocity is round-off: the normal part removed from a velocity along N0.)
    assert sim.dissipation.tangential_damping < 1e-25 * e0
    assert sim.dissipation.sliding == sim.dissipation.rolling == 0.0
    # Along the way too: kinetic + elastic + dissipated stays at the start (2.4 dt/t_c seen, e = 0.1).
    assert np.abs(rows[:, 2] + rows[:, 3] + rows[:, 4] - e0).max() < 3 * sim.dt / tc * e0
    if e == 0.5:
        coarse, _, rows2 = pair_collision(e, steps_per_contact=1000)
        imbalance2 = (rows2[0, 2] - coarse.kinetic_energy()) - coarse.dissipation.normal_damping
        assert imbalance2 / imbalance == pytest.approx(2.0, abs=0.1)  # first order


# ---------------------------------------------------------------------------- oblique impacts on a plane
@functools.cache
def oblique(psi: float, e: float = 1.0, mu: float = 0.3, mu_r: float = 0.0, spin=(0.0, 0.0, 0.0),
            steps_per_contact: int = 2000, vn: float = 0.2):
    """A sphere hitting the lower platen at normal speed vn and tangential speed psi vn (along
    a direction 0.5 rad off x); returns the simulation, the tangential unit vector, Hertz's
    contact time and per-step rows (overlap, |F_t|, F_n, kinetic, elastic, dissipated,
    (1/2)|u|^2 dKt summed)."""
    props = pw_props(e, mu, mu_r)
    _, tc, _ = hertz(mass(R), R, props.youngs_modulus, vn)
    dt = tc / steps_per_contact
    t = np.array([math.cos(0.5), math.sin(0.5), 0.0])
    sim = Simulation([[0.0, 0.0, R + 1.7 * vn * dt]], [R], np.empty((0, 2)), no_bonds(), pp_props(), props, RHO, dt,
                     0.0, 1.0, velocities=[psi * vn * t - [0.0, 0.0, vn]], angular_velocities=[spin],
                     bond_model="musen", contact="musen")
    rows, state = [], {"kt": 0.0, "u2": 0.0, "injected": 0.0}

    def watch(s: Simulation) -> None:
        # The incremental Mindlin spring with an overlap-dependent Kt is not conservative: the
        # energy (1/2) Kt |u|^2 changes by (1/2) |u|^2 dKt without work; summed (trapezoid)
        # here, and the stored energy that vanishes when the contact ends.
        delta = R - s.x[0, 2]
        kt = 8 * props.shear_modulus * math.sqrt(R * delta) if delta > 0 else 0.0
        u2 = float(np.dot(s.bottom_history[0], s.bottom_history[0]))
        if delta > 0:
            state["injected"] += 0.25 * (u2 + state["u2"]) * (kt - state["kt"])
        else:
            state["injected"] -= 0.5 * state["kt"] * state["u2"]
        state["kt"], state["u2"] = kt, u2
        rows.append((delta, np.linalg.norm(s.f[0, :2]), s.f[0, 2], s.kinetic_energy(), s.elastic_contact_energy(),
                     s.dissipation.total, state["injected"]))

    run_through_contact(sim, lambda s: rows[-1][0] > 0, steps_per_contact // 4, watch)
    return sim, t, tc, np.array(rows)


def angular_momentum_about_contact(sim: Simulation, v0: np.ndarray, w0: np.ndarray) -> float:
    """|dw + (5/(2 r)) n x dv_t| relative to |dw|: a tangential impulse J at the contact point
    (-r n from the centre) gives dv = J/m and dw = (-r n) x J/I, I = (2/5) m r^2."""
    n = np.array([0.0, 0.0, 1.0])
    dv = sim.v[0] - v0
    dv[2] = 0.0
    dw = sim.omega[0] - w0
    return float(np.linalg.norm(dw + 2.5 / R * np.cross(n, dv)) / np.linalg.norm(dw))


def test_oblique_impact_beyond_the_sliding_limit_slides_throughout():
    # Rigid-body impact theory: a sphere (I = 2/5 m r^2) slides throughout when
    # v_t/v_n > (7/2) mu (1 + e) (2.1 here); the tangential impulse is then mu J_n = mu m (1 + e) v_n:
    # dv_t = -2 mu v_n t (t the direction of the slip) and dw = (5/2) 2 mu v_n/r n x t.
    mu, vn, psi = 0.3, 0.2, 5.0
    sim, t, _, rows = oblique(psi, mu=mu, vn=vn)
    v0 = psi * vn * t - [0.0, 0.0, vn]
    ft, fn = rows[:, 1], rows[:, 2]
    touching = rows[:, 0] > 0
    assert np.all(ft <= mu * np.abs(fn) * (1 + 1e-12))  # never above the cap
    at_cap = np.isclose(ft[touching], mu * np.abs(fn[touching]), rtol=1e-12)
    assert at_cap.mean() > 0.99  # sliding in all but the first steps
    assert sim.v[0, 2] == pytest.approx(vn, rel=1e-6)  # e = 1 (no damping)
    dv = sim.v[0] - v0
    # Seen: both within 1.6e-9 (the spring reaches the cap in the first step).
    np.testing.assert_allclose(dv[:2], -2 * mu * vn * t[:2], rtol=1e-7)
    np.testing.assert_allclose(sim.omega[0], 5 * mu * vn / R * np.cross([0.0, 0.0, 1.0], t), rtol=1e-7, atol=1e-9)
    assert angular_momentum_about_contact(sim, v0, np.zeros(3)) < 1e-10
    assert sim.dissipation.sliding > 0.0 and sim.dissipation.tangential_damping == 0.0


def test_oblique_impact_far_below_the_sliding_limit_sticks():
    # At v_t/v_n = 0.2, a tenth of the rigid-body sliding limit, the contact sticks but for
    # the first step and the last few, where the normal force is nearly zero (99.6 % of the
    # contact's steps stick): the tangential impulse stays far below mu J_n (the Mindlin spring
    # oscillates about once during the contact and gives most of its impulse back: 0.1 % of
    # mu J_n here). The angular momentum about the contact point is kept.
    mu, vn, psi = 0.3, 0.2, 0.2
    sim, t, _, rows = oblique(psi, mu=mu, vn=vn)
    v0 = psi * vn * t - [0.0, 0.0, vn]
    touching = rows[:, 0] > 0
    stuck = rows[touching, 1] < mu * np.abs(rows[touching, 2]) * (1 - 1e-12)
    assert stuck.mean() > 0.99
    assert np.all(rows[touching, 1] <= mu * np.abs(rows[touching, 2]) * (1 + 1e-12))
    dv_t = np.linalg.norm((sim.v[0] - v0)[:2])
    assert dv_t < 0.01 * 2 * mu * vn
    assert angular_momentum_about_contact(sim, v0, np.zeros(3)) < 1e-10
    assert sim.dissipation.sliding < 1e-5 * rows[0, 3]  # 2.3e-6 seen


def test_undamped_sticking_impact_keeps_its_energy_but_for_mindlins_variable_stiffness():
    # e = 1, mu_s = 100 (no sliding), mu_r = 0, v_t = v_n. The elastic energy
    # (2/5) Fc delta + (1/2) Kt |u|^2 plus the kinetic energy changes only by the energy the
    # incremental spring gains as Kt changes under a stored u, sum (1/2)|u|^2 dKt: 4e-3 of the
    # impact energy here (it makes the sphere leave faster). With it the balance closes to
    # 1.1e-6 (2000 steps per contact; 9e-6 at 500, 3e-6 at 1000: it converges).
    sim, t, _, rows = oblique(1.0, e=1.0, mu=100.0)
    kinetic, elastic, injected = rows[:, 3], rows[:, 4], rows[:, 6]
    e0 = kinetic[0]
    assert 1e-3 * e0 < injected[-1] < 1e-2 * e0
    assert kinetic[-1] - e0 == pytest.approx(injected[-1], rel=2e-3)
    assert np.abs(kinetic + elastic - injected - e0).max() < 1e-5 * e0
    assert sim.dissipation.total == 0.0


def test_damped_oblique_impact_with_spin_dissipates_what_it_loses():
    # e = 0.7, mu_s = 0.3, mu_r = 0.05, v_t = v_n and a spin: normal and tangential damping,
    # sliding and rolling all dissipate. The kinetic energy lost equals the sum of the four
    # (plus Mindlin's variable-stiffness term, as above) to 2.0e-3 of the impact energy with
    # 2000 steps per contact, 4.0e-3 with 1000 (before: with the sliding loss counted as
    # (1/2) Kt (|u_trial|^2 - |u|^2), which counts the step's (1/2) Kt |u_trial - u|^2 as
    # lost too; now the capped force's work against the slip, |F_t| |u_trial - u|).
    spin = (3e2, -2e2, 1e2)
    sim, t, tc, rows = oblique(1.0, e=0.7, mu=0.3, mu_r=0.05, spin=spin)
    d = sim.dissipation
    assert min(d.normal_damping, d.tangential_damping, d.sliding, d.rolling) > 0
    e0 = rows[0, 3]
    imbalance = e0 - sim.kinetic_energy() - d.total + rows[-1, 6]
    assert abs(imbalance) < 3e-3 * e0
    assert np.abs(rows[:, 3] + rows[:, 4] + rows[:, 5] - rows[:, 6] - e0).max() < 3e-3 * e0
    coarse, _, _, rows2 = oblique(1.0, e=0.7, mu=0.3, mu_r=0.05, spin=spin, steps_per_contact=1000)
    imbalance2 = rows2[0, 3] - coarse.kinetic_energy() - coarse.dissipation.total + rows2[-1, 6]
    assert imbalance2 / imbalance == pytest.approx(2.0, abs=0.15)


# ---------------------------------------------------------------------------- rolling
def test_sphere_rolling_on_a_plane_decelerates_by_the_rolling_torque():
    # A sphere held at a fixed overlap on the plane z = 0 (a constant load F_n, as under
    # gravity) rolls along x. Sticking at the contact, m dv/dt = F_t and
    # I dw/dt = -r F_t - mu_r F_n r with v = r w give dv/dt = -mu_r F_n/(m (1 + m r^2/I))
    # = -(5/7) mu_r F_n/m and dw/dt = -(5/7) mu_r F_n/(m r). Velocity Verlet on x, v, w here
    # (z held), with musen_pw_forces.
    props = pw_props(e=0.5, mu=0.5, mu_r=0.05)
    m, inertia, delta, dt = mass(R), 0.4 * mass(R) * R**2, 1e-7, 1e-8
    fn = 4 / 3 * props.youngs_modulus * math.sqrt(R) * delta**1.5
    decel = 5 / 7 * props.rolling_friction * fn / m
    v0 = 0.05
    x = np.array([[0.0, 0.0, R - delta]])
    v = np.array([[v0, 0.0, 0.0]])
    w = np.array([[0.0, v0 / R, 0.0]])  # rolling: the contact point at rest
    u = np.zeros((1, 3))

    def forces(x, v, w, u):
        point, touching = musen_plane_contacts(x, [R], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
        assert touching[0]
        res = musen_pw_forces(x, point, [R], [m], v, w, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], u, props, dt)
        return res.force * [1.0, 1.0, 0.0], res.moment_1, res

    f, tq, res = forces(x, v, w, u)
    assert res.normal_elastic[0] == pytest.approx(fn, rel=1e-9)
    times, vs, ws, sliding = [], [], [], []
    for k in range(1, 3501):
        v = v + 0.5 * dt / m * f
        w = w + 0.5 * dt / inertia * tq
        x = x + dt * v
        f, tq, res = forces(x, v, w, u)
        u = res.tang_overlap
        v = v + 0.5 * dt / m * f
        w = w + 0.5 * dt / inertia * tq
        times.append(k * dt)
        vs.append(v[0, 0])
        ws.append(w[0, 1])
        sliding.append(res.sliding[0])
    times, vs, ws = np.array(times), np.array(vs), np.array(ws)
    assert not any(sliding)
    # After the start-up oscillation of the tangential spring (period 3.6 us, damped with
    # e = 0.5) has decayed; the sphere would stop at 39 us.
    late = times > 12e-6
    slope_v = np.polyfit(times[late], vs[late], 1)[0]
    slope_w = np.polyfit(times[late], ws[late], 1)[0]
    assert slope_v == pytest.approx(-decel, rel=2e-3)
    assert slope_w == pytest.approx(-decel / R, rel=2e-3)
    assert np.abs(vs[late] - R * ws[late]).max() < 1e-3 * v0  # still rolling


def test_spin_between_two_platens_stops_at_the_rolling_torque_rate():
    # A sphere squeezed between the platens spins about z: no tangential force (the contact
    # points do not move), a rolling torque mu_r Fc r from each platen: dw/dt = -2 mu_r Fc r/I
    # exactly, until it stops; then the torque flips with the sign of w and w stays within one
    # step's change of 0. The kinetic energy lost is the rolling dissipation.
    props = pw_props(e=0.5, mu=0.5, mu_r=0.1)
    delta, dt = 1e-7, 1e-8
    w0 = 20.0
    sim = Simulation([[0.0, 0.0, R - delta]], [R], np.empty((0, 2)), no_bonds(), pp_props(), props, RHO, dt, 0.0,
                     2 * R - 2 * delta, angular_velocities=[[0.0, 0.0, w0]], bond_model="musen", contact="musen")
    fc = 4 / 3 * props.youngs_modulus * math.sqrt(R) * delta**1.5
    rate = 2 * props.rolling_friction * fc * R / sim.inertia[0]
    stop = int(w0 / rate / dt)
    e0 = sim.kinetic_energy()
    sim.run(stop - 5)
    assert sim.omega[0, 2] == pytest.approx(w0 - rate * (stop - 5) * dt, rel=1e-9, abs=1e-9 * w0)
    assert sim.force_bottom == pytest.approx(fc, rel=1e-9) and sim.force_top == pytest.approx(fc, rel=1e-9)
    np.testing.assert_allclose(sim.v, 0.0, atol=1e-15)
    assert e0 - sim.kinetic_energy() == pytest.approx(sim.dissipation.rolling, rel=1e-9)
    assert sim.dissipation.total == sim.dissipation.rolling
    sim.run(200)
    assert abs(sim.omega[0, 2]) <= rate * dt


# ---------------------------------------------------------------------------- the Simulation option
def test_contact_option_refuses_contradictions():
    props = pp_props()
    lammps_pair, lammps_wall = reference.contact_models({}, R)
    base = ([[0.0, 0.0, 1e-3]], [R], np.empty((0, 2)), no_bonds())
    with pytest.raises(ValueError, match="rolling"):
        Simulation(*base, props, props, RHO, 1e-8, bond_model="musen", contact="musen", rolling="musen")
    with pytest.raises(ValueError, match="rolling"):
        Simulation(*base, props, props, RHO, 1e-8, bond_model="musen", contact="musen", rolling="sds")
    with pytest.raises(ValueError, match="rolling_friction"):
        Simulation(*base, props, props, RHO, 1e-8, bond_model="musen", contact="musen", rolling_friction=0.1)
    with pytest.raises(TypeError, match="MusenInteraction"):
        Simulation(*base, lammps_pair, lammps_wall, RHO, 1e-8, bond_model="musen", contact="musen")
    with pytest.raises(TypeError, match="ContactModel"):
        Simulation(*base, props, props, RHO, 1e-8, bond_model="musen")
    with pytest.raises(ValueError, match="contact model"):
        Simulation(*base, props, props, RHO, 1e-8, bond_model="musen", contact="hertz")
    sim = Simulation(*base, lammps_pair, lammps_wall, RHO, 1e-8, bond_model="musen")
    assert sim.contact == "lammps" and sim.rolling == "sds" and sim.dissipation is None
    with pytest.raises(ValueError):
        sim.elastic_contact_energy()


def test_pairs_use_the_lower_index_as_src():
    # Two touching spheres, the lower index on top: the force on it is MUSEN's force on src.
    props = pp_props(e=0.5, mu=0.3, mu_r=0.1)
    x = np.array([[1e-5, 2e-5, 1.99 * R], [0.0, 0.0, 0.0]])
    v = np.array([[0.01, 0.0, -0.02], [0.0, 0.03, 0.0]])
    w = np.array([[5.0, -3.0, 2.0], [0.0, 7.0, 1.0]])
    sim = Simulation(x, [R, R], np.empty((0, 2)), no_bonds(), props, props, RHO, 1e-8, platens=False,
                     velocities=v, angular_velocities=w, bond_model="musen", contact="musen")
    sim.run(1)
    # The step's forces: at the new positions with the half-step velocities.
    v_half = sim.v - (0.5 * sim.dt / sim.mass)[:, None] * sim.f
    w_half = sim.omega - (0.5 * sim.dt / sim.inertia)[:, None] * sim.torque
    geometry = reference.musen_pp_geometry(sim.x[[0]], sim.x[[1]], [R], [R], sim.mass[[0]], sim.mass[[1]])
    d, overlap, r_eq, m_eq, touching = geometry
    assert touching[0]
    res = musen_pp_forces(d, overlap, [R], [R], v_half[[0]], v_half[[1]], w_half[[0]], w_half[[1]], r_eq, m_eq,
                          np.zeros((1, 3)), props, sim.dt)
    np.testing.assert_array_equal(sim.f, [res.force[0], -res.force[0]])
    np.testing.assert_array_equal(sim.torque, [res.moment_1[0], res.moment_2[0]])
    np.testing.assert_array_equal(sim._pair_history, res.tang_overlap)
    assert res.force[0, 2] > 0  # src, above, is pushed up


def small_agglomerate(bonds: bool, speed: float = 0.05):
    """Five glass spheres (two sizes) bonded in a chain (or loose), resting between the platens."""
    r = np.array([R, 0.5 * R, R, 0.5 * R, R])
    # Each bonded pair 1 % of R apart (MUSEN's bond length: the centre distance).
    c = math.cos(math.pi / 6)
    x1 = np.array([1.51 * c, 0.0, 1.755]) * R
    x3 = x1 + [0.0, 0.1 * R, math.sqrt(1.01**2 - 0.01) * R]
    x = np.array([[0.0, 0.0, R], x1, [x1[0] + math.sqrt(1.51**2 - 0.755**2 - 0.09) * R, 0.3 * R, R], x3,
                  x3 + [-0.4 * R, -0.3 * R, math.sqrt(1.51**2 - 0.25) * R]])
    pairs = np.array([[0, 1], [1, 2], [1, 3], [3, 4]])
    lengths = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    settings = {"binder": {"normal_strength": 1e12, "tangential_strength": 1e12}}
    if bonds:
        coeffs = reference.musen_bond_coefficients(0.4 * 0.5 * R * np.ones(len(pairs)), lengths, settings)
    else:
        pairs, coeffs = np.empty((0, 2)), no_bonds()
    pair, wall = reference.musen_interactions({})
    z_top = x[:, 2].max() + R + 1e-7
    return Simulation(x, r, pairs, coeffs, pair, wall, RHO, 2e-8, 0.0, z_top, speed, bond_model="musen",
                      contact="musen")


@pytest.mark.parametrize("bonds", [True, False])
def test_compression_energy_balance(bonds):
    # The upper platen (0.05 m/s) pushes five spheres, bonded or loose, down: its work equals
    # the kinetic, bond and contact elastic energies plus what the contacts dissipated, up to
    # the law's own non-conservation: Mindlin's variable stiffness (as above), the
    # pairs' moment arm r_i where the contact velocity uses |rc_i| = r_i |d|/(r_1 + r_2),
    # and the sliding term's overcount (1/2) Kt |u_trial - u|^2 per sliding step. Seen: 0.92 %
    # of the work (bonded, the spheres slide and roll on the platen), 0.13 % (loose: one
    # impact on the platen, one between spheres). A missing term or a wrong sign of the
    # platen's work would be tens of per cent.
    sim = small_agglomerate(bonds)
    sim.run(4000)
    stored = sim.kinetic_energy() + sim.elastic_contact_energy() + (sim.bond_energy() if bonds else 0.0)
    d = sim.dissipation
    assert sim.platen_work > 0
    assert stored + d.total == pytest.approx(sim.platen_work, rel=1.5e-2 if bonds else 3e-3)
    assert d.normal_damping > 0.02 * sim.platen_work and d.rolling > 0.002 * sim.platen_work
    if bonds:
        assert sim.alive.all() and abs(sim.force_bottom) > 0
        assert d.sliding > 0.05 * sim.platen_work and sim.bond_energy() > 0.5 * sim.platen_work
    else:
        assert sim.v[:, 2].min() < -0.05  # the loose spheres were knocked down
