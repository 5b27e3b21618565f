"""Numbers every engine's input needs, derived from the agglomerate and the settings (SI units).

Pure functions on plain arrays: the beam mapping of each bond, its damping, the
time-step limits, Hertz contacts and the rotation of the agglomerate into a test's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wrapper.deck.settings import BinderMaterial, ParticleMaterial, WallMaterial


@dataclass(frozen=True)
class BondCoefficients:
    """Per-bond coefficients of LAMMPS ``bpm/rotational`` (arrays of length m).

    Beam mapping of a binder cylinder of radius R_B and length L (the initial centre
    distance): A = pi R_B^2, I = pi R_B^4/4, J = 2 I,
    Kr = E A/L [N/m], Ks = G A/L [N/m], Kb = E I/L [N m/rad], Kt = G J/L [N m/rad].
    Breakage limits from the strengths: Fcr = sigma A [N], Fcs = tau A [N],
    Tcb = sigma I/R_B [N m], Tct = tau J/R_B [N m].
    Damping (``damping_ratio`` zeta of the critical value of each mode, with the pair's
    reduced mass m* and reduced moment of inertia I*):
    gn = 2 zeta sqrt(Kr m*), gs = 2 zeta sqrt(Ks m*) [N s/m];
    LAMMPS applies the rolling damping torque as 0.5 gr L dw and the twisting one as
    0.5 gt dw, so gr = 4 zeta sqrt(Kb I*)/L [N s] and gt = 4 zeta sqrt(Kt I*) [N m s].
    """

    kr: np.ndarray
    ks: np.ndarray
    kt: np.ndarray
    kb: np.ndarray
    fcr: np.ndarray
    fcs: np.ndarray
    tct: np.ndarray
    tcb: np.ndarray
    gn: np.ndarray
    gs: np.ndarray
    gr: np.ndarray
    gt: np.ndarray
    reduced_mass: np.ndarray
    reduced_inertia: np.ndarray

    def rows(self) -> list[tuple[float, ...]]:
        """One tuple per bond in LAMMPS's reading order:
        Kr Ks Kt Kb Fcr Fcs Tct Tcb gn gs gr gt (the code reads the twisting limit
        before the bending one, unlike the documentation)."""
        cols = (self.kr, self.ks, self.kt, self.kb, self.fcr, self.fcs, self.tct, self.tcb,
                self.gn, self.gs, self.gr, self.gt)
        return [tuple(float(c[k]) for c in cols) for k in range(len(self.kr))]


def sphere_mass(radius: np.ndarray, density: float) -> np.ndarray:
    return density * 4.0 / 3.0 * math.pi * np.asarray(radius) ** 3


def bond_coefficients(
    bond_radius: np.ndarray,
    bond_length: np.ndarray,
    radius_i: np.ndarray,
    radius_j: np.ndarray,
    binder: BinderMaterial,
    particles: ParticleMaterial,
) -> BondCoefficients:
    """Beam mapping, breakage limits and damping of every bond (see the class docstring)."""
    rb = np.asarray(bond_radius, dtype=float)
    length = np.asarray(bond_length, dtype=float)
    area = math.pi * rb**2
    inertia = math.pi * rb**4 / 4.0
    polar = 2.0 * inertia
    e, g = binder.youngs_modulus, binder.shear_modulus
    kr, ks = e * area / length, g * area / length
    kb, kt = e * inertia / length, g * polar / length
    mi, mj = sphere_mass(radius_i, particles.density), sphere_mass(radius_j, particles.density)
    m_red = mi * mj / (mi + mj)
    ii, ij = 0.4 * mi * np.asarray(radius_i) ** 2, 0.4 * mj * np.asarray(radius_j) ** 2
    i_red = ii * ij / (ii + ij)
    zeta = binder.damping_ratio
    return BondCoefficients(
        kr=kr, ks=ks, kt=kt, kb=kb,
        fcr=binder.normal_strength * area,
        fcs=binder.tangential_strength * area,
        tct=binder.tangential_strength * polar / rb,
        tcb=binder.normal_strength * inertia / rb,
        gn=2.0 * zeta * np.sqrt(kr * m_red),
        gs=2.0 * zeta * np.sqrt(ks * m_red),
        gr=4.0 * zeta * np.sqrt(kb * i_red) / length,
        gt=4.0 * zeta * np.sqrt(kt * i_red),
        reduced_mass=m_red,
        reduced_inertia=i_red,
    )


def rayleigh_timestep(radius: float, particles: ParticleMaterial) -> float:
    """Rayleigh time step [s] of a sphere: pi r sqrt(rho/G) / (0.1631 nu + 0.8766)."""
    nu = particles.poisson_ratio
    return math.pi * radius * math.sqrt(particles.density / particles.shear_modulus) / (
        0.1631 * nu + 0.8766
    )


def bond_timestep(coeffs: BondCoefficients) -> float:
    """Shortest oscillation time [s] 1/omega = sqrt(m*/K) over all bonds and modes."""
    if len(coeffs.kr) == 0:
        return math.inf
    m, i = coeffs.reduced_mass, coeffs.reduced_inertia
    return float(
        min(
            np.min(np.sqrt(m / coeffs.kr)),
            np.min(np.sqrt(m / coeffs.ks)),
            np.min(np.sqrt(i / coeffs.kb)),
            np.min(np.sqrt(i / coeffs.kt)),
        )
    )


def effective_wall_modulus(particles: ParticleMaterial, wall: WallMaterial) -> float:
    """Young's modulus [Pa] to give LAMMPS's wall fix so the glass-wall contact is right.

    A ``fix wall/gran`` with ``hertz/material`` uses its own E and nu for both bodies:
    E* = E / (2 (1 - nu^2)). The true E* of particle against wall is
    ((1 - nu_p^2)/E_p + (1 - nu_w^2)/E_w)^-1; with the particle's nu in the fix, the
    fix's E that reproduces it is 2 (1 - nu_p^2) E*.
    """
    e_star = 1.0 / (
        (1.0 - particles.poisson_ratio**2) / particles.youngs_modulus
        + (1.0 - wall.poisson_ratio**2) / wall.youngs_modulus
    )
    return 2.0 * (1.0 - particles.poisson_ratio**2) * e_star


def hertz_estar(e1: float, nu1: float, e2: float, nu2: float) -> float:
    """Effective modulus E* = ((1 - nu1^2)/E1 + (1 - nu2^2)/E2)^-1 [Pa] of a Hertz contact."""
    return 1.0 / ((1.0 - nu1**2) / e1 + (1.0 - nu2**2) / e2)


def mindlin_gstar(e1: float, nu1: float, e2: float, nu2: float) -> float:
    """MUSEN's effective shear modulus G* = ((2 - nu1)/G1 + (2 - nu2)/G2)^-1 [Pa],
    G = E/(2 (1 + nu)) (``CSimplifiedScene::CalculateInteractionProperty``)."""
    g1, g2 = e1 / (2.0 * (1.0 + nu1)), e2 / (2.0 * (1.0 + nu2))
    return 1.0 / ((2.0 - nu1) / g1 + (2.0 - nu2) / g2)


def hertz_contact_time(mass: float, radius: float, estar: float, velocity: float) -> float:
    """Duration [s] of an elastic Hertz impact of a sphere on a rigid-mass plane:
    2.87 (m^2 / (R E*^2 v))^(1/5) (Johnson, Contact Mechanics, 11.4)."""
    return 2.87 * (mass**2 / (radius * estar**2 * velocity)) ** 0.2


def rotation_to_z(direction: tuple[float, float, float]) -> np.ndarray:
    """Rotation matrix Q with Q d = e_z for a unit vector d (identity for d = e_z exactly).

    Rodrigues' formula about the axis d x e_z; d = -e_z is turned by pi about x.
    """
    d = np.asarray(direction, dtype=float)
    z = np.array([0.0, 0.0, 1.0])
    if np.array_equal(d, z):
        return np.eye(3)
    c = float(d @ z)
    if c <= -1.0 + 1e-15:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(d, z)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)
