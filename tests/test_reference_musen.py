"""reference/'s MUSEN models: the elastic solid bond and the rolling resistance, against
closed forms that follow from the equations of MUSEN's ModelSBElastic and Hertz-Mindlin."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import reference
from reference import MusenBondCoefficients, MusenBondState, Simulation, musen_bond_forces

R = 1e-4  # sphere radius [m]
D = 1e-4  # bond diameter [m]
L0 = 2.02e-4  # initial bond length [m]: a small gap, no sphere contact
E = 4e8  # binder Young's modulus [Pa]
NU = 0.3
G = E / (2 * (1 + NU))
SIGMA = TAU = 5e7  # [Pa]
DT = 2e-8  # [s]
AREA = math.pi * D**2 / 4
INERTIA = math.pi * D**4 / 64
DENSITY = 2500.0
N0 = np.array([1.0, 2.0, -0.5]) / math.sqrt(5.25)  # a generic bond direction
E1 = np.array([2.0, -1.0, 0.0]) / math.sqrt(5.0)  # perpendicular to N0
E2 = np.cross(N0, E1)


def coefficients(m: int = 1, length: float = L0, mode: int = 1) -> MusenBondCoefficients:
    one = np.ones(m)
    return MusenBondCoefficients(youngs_modulus=E * one, shear_modulus=G * one, diameter=D * one,
                                 initial_length=length * one, normal_strength=SIGMA * one,
                                 tangential_strength=TAU * one, consider_breakage=mode)


LEFT, RIGHT = np.array([0]), np.array([1])


def drive(x_of_step, v, omega, steps: int, c: MusenBondCoefficients | None = None):
    """``steps`` increments of one bond between spheres 0 (left) and 1 under prescribed motion:
    positions ``x_of_step(k)`` (k = 0 is the setup), constant ``v`` and ``omega``."""
    c = c or coefficients()
    x = x_of_step(0)
    state = MusenBondState.zeros(1)
    state.prev_bond[:] = x[0] - x[1]
    res = musen_bond_forces(LEFT, RIGHT, x, v, omega, state, c, DT, increment=False)
    for k in range(1, steps + 1):
        res = musen_bond_forces(LEFT, RIGHT, x_of_step(k), v, omega, res.state, c, DT, increment=True)
    return res


def at_rest(k: int) -> np.ndarray:
    return np.array([L0 * N0, [0.0, 0.0, 0.0]])


def zeros() -> np.ndarray:
    return np.zeros((2, 3))


def norm(a) -> float:
    return float(np.linalg.norm(a))


# ---------------------------------------------------------------------------- (a) tension
def test_axial_stretch_gives_e_a_strain_and_no_shear():
    steps, u = 100, 0.0505  # stretch u k dt = 1e-3 L0
    v = zeros()
    v[0] = u * N0
    res = drive(lambda k: np.array([(L0 + u * k * DT) * N0, [0.0, 0.0, 0.0]]), v, zeros(), steps)
    strain = u * steps * DT / L0
    fn = E * AREA * strain
    assert res.strain[0] == pytest.approx(strain, rel=1e-9)
    np.testing.assert_allclose(res.normal_force[0], -fn * N0, rtol=1e-9)  # on the left: towards the right
    np.testing.assert_allclose(res.force_on_left[0], -fn * N0, rtol=1e-9)
    assert norm(res.tangential_force) < 1e-12 * fn
    assert norm(res.torque_on_left) < 1e-12 * fn * L0
    assert norm(res.torque_on_right) < 1e-12 * fn * L0
    assert res.normal_stress[0] == pytest.approx(E * strain, rel=1e-9)


# ---------------------------------------------------------------------------- (b) twisting
def test_twist_rate_gives_torsion_g_j_over_l_times_angle():
    steps, w = 200, 500.0
    omega = zeros()
    omega[0] = w * N0  # sum of the spins along the axis: Phi is along the moment, M leaves it alone
    res = drive(at_rest, zeros(), omega, steps)
    polar = 2 * INERTIA
    expected = G * polar / L0 * (w * steps * DT)  # = k dt w 2 I G / L0
    np.testing.assert_allclose(res.state.normal_moment[0], -expected * N0, rtol=1e-12)
    assert norm(res.state.tangential_moment) < 1e-12 * expected
    assert norm(res.tangential_force) * L0 < 1e-12 * expected
    np.testing.assert_allclose(res.torque_on_left[0], -expected * N0, rtol=1e-12)
    np.testing.assert_allclose(res.torque_on_right[0], expected * N0, rtol=1e-12)
    assert res.torsion_stress[0] == pytest.approx(expected * D / (4 * INERTIA), rel=1e-12)


# ---------------------------------------------------------------------------- (c) bending
def test_bending_rate_gives_e_i_over_l_times_angle():
    steps, w = 200, 500.0
    omega = zeros()
    omega[0], omega[1] = w * E1, -w * E1  # relative rate 2w, no sum: no shear, M = 1
    res = drive(at_rest, zeros(), omega, steps)
    expected = E * INERTIA / L0 * (2 * w * steps * DT)
    np.testing.assert_allclose(res.state.tangential_moment[0], -expected * E1, rtol=1e-12)
    assert not res.tangential_force.any()
    assert norm(res.state.normal_moment) < 1e-12 * expected
    np.testing.assert_allclose(res.torque_on_left[0], -expected * E1, rtol=1e-12)
    np.testing.assert_allclose(res.torque_on_right[0], expected * E1, rtol=1e-12)
    assert res.bending_stress[0] == pytest.approx(expected * D / (2 * INERTIA), rel=1e-12)


def test_one_sided_bending_also_shears_through_the_sum_of_spins():
    # Only the left sphere turns: its surface at the bond's middle moves with w x (-r_AC),
    # so the overlap grows by w x r_AC dt per step and the shear force opposes that motion.
    steps, w = 200, 500.0
    omega = zeros()
    omega[0] = w * E1
    res = drive(at_rest, zeros(), omega, steps)
    bend = E * INERTIA / L0 * (w * steps * DT)
    np.testing.assert_allclose(res.state.tangential_moment[0], -bend * E1, rtol=1e-12)
    shear = G * AREA / L0 * (w * steps * DT) * L0 / 2
    np.testing.assert_allclose(res.tangential_force[0], shear * np.cross(E1, N0), rtol=1e-12)
    unsym = np.cross(0.5 * L0 * N0, res.tangential_force[0])
    np.testing.assert_allclose(res.torque_on_left[0], -bend * E1 - unsym, rtol=1e-12)
    np.testing.assert_allclose(res.torque_on_right[0], bend * E1 - unsym, rtol=1e-12)


# ---------------------------------------------------------------------------- (d) shear
def test_transverse_velocity_gives_g_a_over_l_times_displacement():
    steps, u = 100, 0.0101  # u k dt = 1e-4 L0
    v = zeros()
    v[0] = u * E1
    res = drive(lambda k: np.array([L0 * N0 + u * k * DT * E1, [0.0, 0.0, 0.0]]), v, zeros(), steps)
    expected = G * AREA / L0 * u * steps * DT
    assert norm(res.tangential_force[0]) == pytest.approx(expected, rel=1e-6)
    direction = res.tangential_force[0] / expected
    assert np.dot(direction, -E1) == pytest.approx(1.0, rel=1e-6)  # against the motion
    # MUSEN's M turns the overlap by |PrevBond x bond| (unnormalised, ~L0^2 times the angle),
    # so it keeps about half the bond's turn (1e-4 rad here) along the new normal.
    assert norm(direction + E1) < 1e-4
    # Angular momentum balance: x_L x F + x_R x (-F) + the two torques vanish (F_n is along the bond).
    x = np.array([L0 * N0 + u * steps * DT * E1, [0.0, 0.0, 0.0]])
    total = np.cross(x[0] - x[1], res.force_on_left[0]) + res.torque_on_left[0] + res.torque_on_right[0]
    assert norm(total) < 1e-12 * expected * L0


# ---------------------------------------------------------------------------- MUSEN's matrix M
def test_stored_moments_are_carried_by_musens_matrix():
    """With no relative spin the moments only move with M(t, Phi); written out, MUSEN's
    matrix is M v = v + t x v + v x Phi + (t . Phi) v - Phi (t . v). A 1 m bond turning by
    0.05 rad and spinning by 0.05 rad in the step makes every term of M count."""
    rng = np.random.default_rng(7)
    x_prev = np.array([N0, [0.0, 0.0, 0.0]])
    x = np.array([N0 + 0.04 * E1 + 0.03 * E2, [1e-3, -2e-3, 3e-3]])
    omega = np.tile((0.05 * N0 + 0.02 * E1) / DT, (2, 1))  # equal spins: w_rel = 0, w_sum = 2 w
    state = MusenBondState(rng.normal(size=(1, 3)) * 1e-3, rng.normal(size=(1, 3)),
                           rng.normal(size=(1, 3)), (x_prev[0] - x_prev[1])[None])
    c = coefficients(length=1.0)
    res = musen_bond_forces(LEFT, RIGHT, x, zeros(), omega, state, c, DT, increment=True)
    bond = x[0] - x[1]
    n = bond / norm(bond)
    t = np.cross(state.prev_bond[0], bond)
    phi = n * (np.dot(2 * omega[0], n) * DT * 0.5)
    assert 0.01 < norm(t) < 0.1 and 0.01 < norm(phi) < 0.1

    def m_times(vec):
        return vec + np.cross(t, vec) + np.cross(vec, phi) + np.dot(t, phi) * vec - phi * np.dot(t, vec)

    np.testing.assert_allclose(res.state.normal_moment[0], m_times(state.normal_moment[0]), rtol=1e-13, atol=0)
    np.testing.assert_allclose(res.state.tangential_moment[0], m_times(state.tangential_moment[0]), rtol=1e-13)
    np.testing.assert_array_equal(res.state.prev_bond[0], bond)
    # Without increment nothing moves.
    still = musen_bond_forces(LEFT, RIGHT, x, zeros(), omega, state, c, DT, increment=False)
    for k in ("tangential_overlap", "normal_moment", "tangential_moment", "prev_bond"):
        np.testing.assert_array_equal(getattr(still.state, k), getattr(state, k))


def test_setup_evaluations_use_the_stored_history():
    positions = [[0.0, 0.0, 0.0], list(L0 * N0)]
    omega = np.array([3e3 * N0 + 1e3 * E1, -500.0 * E2])
    v = np.array([0.02 * E1, -0.01 * N0])
    sim = bonded_pair(positions, velocities=v, angular_velocities=omega)
    for k in ("tangential_overlap", "normal_moment", "tangential_moment"):
        assert not getattr(sim.musen_state, k).any()  # the first evaluation increments nothing
    np.testing.assert_array_equal(sim.musen_state.prev_bond[0], sim.x[0] - sim.x[1])
    # A setup evaluation (resetup_every) finds the forces of the step before it: a bond
    # with no contacts runs bit for bit the same.
    again = bonded_pair(positions, velocities=v, angular_velocities=omega)
    sim.run(100)
    again.run(100, resetup_every=7)
    for name in ("x", "v", "omega", "f", "torque"):
        np.testing.assert_array_equal(getattr(sim, name), getattr(again, name))
    assert sim.musen_state.tangential_overlap.any()


# ---------------------------------------------------------------------------- (e) breakage
def loaded(strain: float = 0.0, bending: float = 0.0, shear: float = 0.0, torsion: float = 0.0, mode: int = 1):
    """One bond evaluated from a stored state with the given strain and stresses s2, t1, t2 [Pa]."""
    c = coefficients(length=L0 / (1 + strain), mode=mode)
    x = np.array([L0 * N0, [0.0, 0.0, 0.0]])
    state = MusenBondState.zeros(1)
    state.prev_bond[:] = x[0] - x[1]
    state.tangential_moment[:] = bending * 2 * INERTIA / D * E1
    state.tangential_overlap[:] = shear * AREA / (G * AREA / c.initial_length[0]) * E2
    state.normal_moment[:] = torsion * 4 * INERTIA / D * N0
    return musen_bond_forces(LEFT, RIGHT, x, zeros(), zeros(), state, c, DT, increment=False)


def broken(**kw) -> bool:
    return bool(loaded(**kw).broken[0])


@pytest.mark.parametrize("mode", [1, 2])
def test_tension_just_above_strength_breaks_compression_does_not(mode):
    limit = SIGMA / E
    assert broken(strain=limit * (1 + 1e-6), mode=mode)
    assert not broken(strain=limit * (1 - 1e-6), mode=mode)
    assert not broken(strain=-limit * (1 + 1e-6), mode=mode)
    assert not broken(strain=-10 * limit, mode=mode)
    res = loaded(strain=-limit)
    assert res.normal_stress[0] == pytest.approx(-SIGMA, rel=1e-9)  # s1 < 0 in compression


def test_compression_offsets_bending():
    assert broken(bending=1.2 * SIGMA)  # s2 alone
    assert broken(strain=0.5 * SIGMA / E, bending=0.6 * SIGMA)
    assert not broken(strain=-0.5 * SIGMA / E, bending=1.2 * SIGMA)  # s1 + s2 = 0.7 sigma
    assert broken(strain=-0.1 * SIGMA / E, bending=1.2 * SIGMA)  # 1.1 sigma


def test_criterion_two_differs_from_one_under_combined_loads():
    both = dict(strain=0.6 * SIGMA / E, bending=0.6 * SIGMA)
    assert broken(**both, mode=1) and not broken(**both, mode=2)
    both = dict(shear=0.6 * TAU, torsion=0.6 * TAU)
    assert broken(**both, mode=1) and not broken(**both, mode=2)
    for load in ("shear", "torsion", "bending"):
        assert broken(**{load: 1.01 * TAU}, strain=1e-9, mode=2)
        assert not broken(**{load: 0.99 * TAU}, strain=1e-9, mode=2)
    # Alternative rule: bending alone breaks only in tension.
    assert not broken(bending=1.5 * SIGMA, strain=-1e-6, mode=2)
    assert broken(bending=1.5 * SIGMA, strain=-1e-6, mode=1)
    # No breakage at all.
    assert not broken(strain=10 * SIGMA / E, bending=5 * SIGMA, shear=5 * TAU, torsion=5 * TAU, mode=0)


def bonded_pair(positions, bonds=((0, 1),), c=None, **kw) -> Simulation:
    pair, wall = reference.contact_models({}, R)
    c = c or coefficients(len(bonds))
    return Simulation(positions, [R] * len(positions), bonds, c, pair, wall, DENSITY, DT, platens=False,
                      bond_model="musen", **kw)


def test_a_bond_that_breaks_applies_no_force_then_or_later():
    strain = SIGMA / E * (1 + 1e-6)
    positions = [[0.0, 0.0, 0.0], list(L0 * N0)]
    sim = bonded_pair(positions, bonds=[(1, 0)], c=coefficients(length=L0 / (1 + strain)))
    assert sim.record.broken == [(0, 0, 1)]
    assert not sim.alive.any() and not sim.f.any() and not sim.torque.any()
    sim.run(5)
    assert sim.record.broken == [(0, 0, 1)] and not sim.f.any()
    # Just below the strength it holds and pulls the spheres together.
    sim = bonded_pair(positions, bonds=[(1, 0)], c=coefficients(length=L0 / (1 + SIGMA / E * (1 - 1e-6))))
    assert sim.record.broken == [] and sim.alive.all()
    np.testing.assert_allclose(sim.f[1], -sim.f[0])
    assert np.dot(sim.f[1], N0) < 0
    np.testing.assert_array_equal(sim.musen_state.prev_bond[0], sim.x[0] - sim.x[1])  # left = lower index


# ---------------------------------------------------------------------------- (f) rolling
def e_star_wall() -> float:
    s = reference.materials.section({}, "particles"), reference.materials.section({}, "wall")
    return 1.0 / ((1 - s[0]["poisson_ratio"] ** 2) / s[0]["youngs_modulus"]
                  + (1 - s[1]["poisson_ratio"] ** 2) / s[1]["youngs_modulus"])


def models_without_rolling():
    pair, wall = reference.contact_models({}, R)
    return dataclasses.replace(pair, mu_roll=0.0), dataclasses.replace(wall, mu_roll=0.0)


def empty_bonds():
    return reference.musen_bond_coefficients(np.empty(0), np.empty(0), {})


def on_platen(positions, radii, omega, rolling, mu_r=0.1, **kw) -> Simulation:
    pair, wall = models_without_rolling()
    return Simulation(positions, radii, np.empty((0, 2)), empty_bonds(), pair, wall, DENSITY, DT, 0.0, 1.0,
                      angular_velocities=omega, bond_model="musen", rolling=rolling, rolling_friction=mu_r, **kw)


def test_rolling_torque_on_a_sphere_resting_on_the_platen():
    mu_r, delta = 0.1, 1e-7
    omega = np.array([[300.0, -200.0, 50.0]])
    pos = [[0.0, 0.0, R - delta]]
    with_rolling = on_platen(pos, [R], omega, "musen", mu_r)
    without = on_platen(pos, [R], omega, "sds", mu_r)
    torque = with_rolling.torque[0] - without.torque[0]
    magnitude = mu_r * R * 4 / 3 * e_star_wall() * math.sqrt(R) * delta**1.5
    np.testing.assert_allclose(torque, -magnitude * omega[0] / norm(omega[0]), rtol=1e-9)
    # No spin, no rolling torque; a spin too small to be significant neither.
    for w in (0.0, 1e-101):
        sim = on_platen(pos, [R], np.full((1, 3), w), "musen", mu_r)
        ref = on_platen(pos, [R], np.full((1, 3), w), "sds", mu_r)
        np.testing.assert_array_equal(sim.torque, ref.torque)


def test_rolling_torque_at_every_step_from_all_contacts():
    # A sphere on the platen with a smaller one resting on it: the lower one gets
    # mu_r r_1 (F_wall + F_pair), the upper one mu_r r_2 F_pair.
    mu_r, r2 = 0.2, 0.7 * R
    d1, dp = 1e-7, 5e-8
    positions = [[0.0, 0.0, R - d1], [0.0, 0.0, 2 * R - d1 + r2 - dp]]
    omega = np.array([[0.0, 0.0, 4000.0], [0.0, 0.0, -900.0]])  # about the platen's normal and the pair's
    pair, wall = models_without_rolling()
    pair, wall = dataclasses.replace(pair, twisting=False), dataclasses.replace(wall, twisting=False)
    sim = Simulation(positions, [R, r2], np.empty((0, 2)), empty_bonds(), pair, wall, DENSITY, DT, 0.0, 1.0,
                     angular_velocities=omega, bond_model="musen", rolling="musen", rolling_friction=mu_r)
    p = reference.materials.section({}, "particles")
    e_pp = p["youngs_modulus"] / (2 * (1 - p["poisson_ratio"] ** 2))

    def expected(s: Simulation, omega: np.ndarray) -> np.ndarray:
        radii = np.array([R, r2])
        walls = 4 / 3 * e_star_wall() * np.sqrt(radii) * np.clip(radii - s.x[:, 2], 0, None) ** 1.5
        overlap = R + r2 - norm(s.x[0] - s.x[1])
        pair_force = 4 / 3 * e_pp * math.sqrt(R * r2 / (R + r2)) * overlap**1.5
        load = walls + pair_force
        return -mu_r * radii[:, None] * load[:, None] * omega / np.linalg.norm(omega, axis=1)[:, None]

    # Spins along z, no twisting resistance: the rolling torque is the only torque.
    np.testing.assert_allclose(sim.torque, expected(sim, sim.omega), rtol=1e-9)
    assert sim.x[1, 2] > r2  # the upper sphere only touches the lower one
    sim.run(3)
    # The step's forces come from the half-step spin (before the second half kick).
    half_step = sim.omega - (0.5 * DT / sim.inertia)[:, None] * sim.torque
    np.testing.assert_allclose(sim.torque, expected(sim, half_step), rtol=1e-9)
    assert np.all(np.sum(sim.torque * half_step, axis=1) < 0)


def test_musen_rolling_needs_the_contact_models_rolling_off():
    pair, wall = reference.contact_models({}, R)
    with pytest.raises(ValueError, match="mu_roll"):
        Simulation([[0.0, 0.0, R]], [R], np.empty((0, 2)), empty_bonds(), pair, wall, DENSITY, DT,
                   bond_model="musen", rolling="musen", rolling_friction=0.1)
    with pytest.raises(TypeError):
        Simulation([[0.0, 0.0, R]], [R], np.empty((0, 2)), empty_bonds(), pair, wall, DENSITY, DT)


# ---------------------------------------------------------------------------- (g) antisymmetry
def test_swapping_the_two_spheres_gives_the_same_forces_bit_for_bit():
    rng = np.random.default_rng(3)
    radii = [R, 0.8 * R]
    a = np.array([0.0, 0.0, 0.0])
    b = a + (1.8 * R + 1e-6) * N0
    v = rng.normal(size=(2, 3)) * 0.01
    w = rng.normal(size=(2, 3)) * 300.0
    c = coefficients(length=(1.8 * R + 1e-6) * (1 - 1e-4))
    pair, wall = reference.contact_models({}, R)

    def make(order):
        return Simulation(np.array([a, b])[order], np.array(radii)[order], [(0, 1)], c, pair, wall, DENSITY, DT,
                          platens=False, velocities=v[order], angular_velocities=w[order], bond_model="musen")

    first, second = make([0, 1]), make([1, 0])
    for _ in range(4):
        first.run(50)
        second.run(50)
        for name in ("x", "v", "omega", "f", "torque"):
            np.testing.assert_array_equal(getattr(first, name), getattr(second, name)[[1, 0]], err_msg=name)
        for name in ("tangential_overlap", "normal_moment", "tangential_moment", "prev_bond"):
            np.testing.assert_array_equal(getattr(first.musen_state, name), -getattr(second.musen_state, name))
    assert norm(first.musen_state.normal_moment) > 0 and norm(first.musen_state.tangential_overlap) > 0


# ---------------------------------------------------------------------------- integration
def test_bonded_pair_with_relative_spin_oscillates_with_bounded_energy():
    positions = [[0.0, 0.0, 0.0], list(L0 * N0)]
    omega = np.array([2e3 * N0 + 1e3 * E1, -2e3 * N0])
    sim = bonded_pair(positions, angular_velocities=omega)
    energy0 = sim.kinetic_energy() + sim.bond_energy()
    twist, energies, bond = [], [], []

    def watch(s: Simulation) -> None:
        twist.append(float(np.dot(s.musen_state.normal_moment[0], N0)))
        bond.append(s.bond_energy())
        energies.append(s.kinetic_energy() + bond[-1])

    sim.run(3000, callback=watch)
    twist, energies = np.array(twist), np.array(energies)
    assert sim.alive.all() and np.all(np.isfinite(sim.x))
    assert twist.min() < -0.5 * np.abs(twist).max() and twist.max() > 0.5 * np.abs(twist).max()
    assert np.count_nonzero(np.diff(np.sign(twist)) != 0) >= 6  # several periods
    assert np.abs(energies - energy0).max() < 1e-3 * energy0  # no damping: conserved (5e-5 seen)
    assert max(bond) > 0.5 * energy0  # the energy moves between spin and bond
    momentum = sim.mass[:, None] * sim.v
    assert np.abs(momentum).max() > 0 and norm(momentum.sum(axis=0)) < 1e-12 * np.abs(momentum).max()
    assert norm(sim.f[0] + sim.f[1]) < 1e-12 * norm(sim.f[0])


# ---------------------------------------------------------------------------- settings
def test_musen_bond_coefficients_from_settings():
    settings = {"binder": {"youngs_modulus": 1e9, "poisson_ratio": 0.25, "normal_strength": 3e7,
                           "tangential_strength": 2e7}}
    c = reference.musen_bond_coefficients(np.array([1e-5, 2e-5]), np.array([3e-4, 4e-4]), settings, 2)
    np.testing.assert_array_equal(c.youngs_modulus, [1e9, 1e9])
    np.testing.assert_allclose(c.shear_modulus, 1e9 / 2.5)
    np.testing.assert_array_equal(c.diameter, [2e-5, 4e-5])
    np.testing.assert_array_equal(c.initial_length, [3e-4, 4e-4])
    np.testing.assert_array_equal(c.normal_strength, [3e7, 3e7])
    np.testing.assert_array_equal(c.tangential_strength, [2e7, 2e7])
    assert c.consider_breakage == 2
    np.testing.assert_allclose(c.area, math.pi * np.array([2e-5, 4e-5]) ** 2 / 4)
    np.testing.assert_allclose(c.inertia, math.pi * np.array([2e-5, 4e-5]) ** 4 / 64)
    assert c.subset(np.array([1])).diameter.tolist() == [4e-5]
    with pytest.raises(ValueError):
        dataclasses.replace(c, consider_breakage=3)
    assert reference.rolling_model({}) == "sds"
    assert reference.rolling_model({"contact": {"rolling_model": "musen"}}) == "musen"
    assert reference.rolling_friction({}) == 0.05
