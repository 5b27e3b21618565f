"""MUSEN's elastic solid bond (``ModelSBElastic``), vectorised over bonds.

Written from the equations of MUSEN's ``CModelSBElastic::CalculateSB`` and
``ConsolidatePart``, operation for operation, so that a LAMMPS implementation of the same
law can be compared with it to round-off. Notation (MUSEN's names in brackets); L is the
sphere with the lower index (MUSEN's "left"), R the higher ("right"):

- ``bond = x_L - x_R`` [currentBond], ``d = |bond|``, ``n = bond/d`` [currentContact],
  ``r_AC = bond/2``;
- ``w_rel = w_L - w_R`` [relAngleVel], ``w_sum = w_L + w_R`` [sumAngleVelocity],
  ``v_rel = v_L - v_R - w_sum x r_AC`` [relativeVelocity];
- ``t = PrevBond x bond`` [tempVector] (the *unnormalised* cross product, as in MUSEN),
  ``Phi = n (w_sum . n) dt/2`` and MUSEN's 3x3 matrix ``M(t, Phi)`` (see :func:`_matrix`),
  which carries the stored vectors along with the bond's rotation;
- the increments, with ``v_t``, ``w_n``, ``w_t`` the parts of ``v_rel`` and ``w_rel``
  across and along ``n``:
  ``TangentialOverlap = M TangentialOverlap - v_t dt``,
  ``NormalMoment = M NormalMoment - w_n dt 2 I G/L0``,
  ``TangentialMoment = M TangentialMoment - w_t dt E I/L0``,
  then ``PrevBond = bond``;
- the forces: normal ``F_n = -n A E strain`` with ``strain = (d - L0)/L0``, tangential
  ``F_t = TangentialOverlap G A/L0``, total ``F = F_n + F_t``, ``U = r_AC x F_t``
  [UnsymMoment];
- on L: ``+F`` and torque ``M_n + M_t - U``; on R: ``-F`` and ``-(M_n + M_t + U)``.

``A = pi D^2/4`` [CrossCut], ``I = pi D^4/64`` [AxialMoment], D the bond diameter, E the
binder's Young's modulus [NormalStiffness], G its shear modulus [TangentialStiffness].

Breakage (``CONSIDER_BREAKAGE``), from the values just computed, with
``s1 = +-|F_n|/A`` (minus when ``strain <= 0``), ``s2 = |M_t| D/(2 I)``,
``t1 = |F_t|/A``, ``t2 = |M_n| D/(4 I)``:

- 0: never;
- 1 (standard): ``s1 + s2 >= sigma`` or ``t1 + t2 >= tau``;
- 2 (alternative): ``s1 >= sigma`` or (``s2 >= sigma`` and ``strain > 0``) or
  ``t1 >= tau`` or ``t2 >= tau``.

The bond has no damping. SI units throughout: m, m/s, rad/s, N, N m, Pa.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reference.quaternion import cross

BREAKAGE_MODES = (0, 1, 2)


@dataclass(frozen=True)
class MusenBondCoefficients:
    """Per-bond arrays of MUSEN's elastic bond, SI units.

    ``youngs_modulus`` E [Pa], ``shear_modulus`` G [Pa], ``diameter`` D [m] (twice the
    bond radius), ``initial_length`` L0 [m] (the reference length, an input: the
    generator's centre distance, not measured at the start), ``normal_strength`` sigma
    [Pa], ``tangential_strength`` tau [Pa]; ``consider_breakage`` is MUSEN's model
    parameter ``CONSIDER_BREAKAGE`` (0, 1 or 2, one for all bonds).
    """

    youngs_modulus: np.ndarray
    shear_modulus: np.ndarray
    diameter: np.ndarray
    initial_length: np.ndarray
    normal_strength: np.ndarray
    tangential_strength: np.ndarray
    consider_breakage: int = 1

    def __post_init__(self) -> None:
        if self.consider_breakage not in BREAKAGE_MODES:
            raise ValueError(f"consider_breakage must be one of {BREAKAGE_MODES}, not {self.consider_breakage!r}")

    @property
    def area(self) -> np.ndarray:
        """Cross-section A = pi D^2/4 [m^2] (MUSEN's CrossCut, in its order of operations)."""
        d = np.asarray(self.diameter, dtype=float)
        return math.pi * d * d / 4

    @property
    def inertia(self) -> np.ndarray:
        """Second moment of area I = pi D^4/64 [m^4] (MUSEN's AxialMoment)."""
        d = np.asarray(self.diameter, dtype=float)
        return math.pi * d * d * d * d / 64

    def subset(self, keep: np.ndarray) -> "MusenBondCoefficients":
        arrays = {k: np.asarray(getattr(self, k))[keep] for k in self.__dataclass_fields__ if k != "consider_breakage"}
        return MusenBondCoefficients(**arrays, consider_breakage=self.consider_breakage)


@dataclass
class MusenBondState:
    """The history of each bond, (m, 3) arrays: ``tangential_overlap`` [m],
    ``normal_moment`` and ``tangential_moment`` [N m] (all start at zero) and
    ``prev_bond`` [m], the bond vector x_L - x_R of the last increment."""

    tangential_overlap: np.ndarray
    normal_moment: np.ndarray
    tangential_moment: np.ndarray
    prev_bond: np.ndarray

    @classmethod
    def zeros(cls, m: int) -> "MusenBondState":
        return cls(np.zeros((m, 3)), np.zeros((m, 3)), np.zeros((m, 3)), np.zeros((m, 3)))

    def subset(self, keep: np.ndarray) -> "MusenBondState":
        return MusenBondState(*(getattr(self, k)[keep] for k in self.__dataclass_fields__))

    def assign(self, index: np.ndarray, other: "MusenBondState") -> None:
        """self[index] = other, field by field."""
        for k in self.__dataclass_fields__:
            getattr(self, k)[index] = getattr(other, k)


@dataclass
class MusenBondResult:
    force_on_left: np.ndarray  # F = F_n + F_t on the lower-index sphere; the other gets -F [N]
    torque_on_left: np.ndarray  # M_n + M_t - U [N m]
    torque_on_right: np.ndarray  # -(M_n + M_t + U) [N m]
    normal_force: np.ndarray  # F_n [N]
    tangential_force: np.ndarray  # F_t [N]
    unsym_moment: np.ndarray  # U = r_AC x F_t [N m]
    strain: np.ndarray  # (d - L0)/L0 [-]
    normal_stress: np.ndarray  # s1 [Pa]
    bending_stress: np.ndarray  # s2 [Pa]
    shear_stress: np.ndarray  # t1 [Pa]
    torsion_stress: np.ndarray  # t2 [Pa]
    broken: np.ndarray  # the breakage rule of ``consider_breakage`` holds [bool]
    state: MusenBondState  # the history after this evaluation


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _length(a: np.ndarray) -> np.ndarray:
    return np.sqrt(_dot(a, a))


def _matrix(t: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """MUSEN's (m, 3, 3) matrix M of ``tempVector`` t and ``Phi``, row by row as written."""
    tx, ty, tz = t[:, 0], t[:, 1], t[:, 2]
    px, py, pz = phi[:, 0], phi[:, 1], phi[:, 2]
    m = np.empty((len(t), 3, 3))
    m[:, 0, 0] = 1 + tz * pz + ty * py
    m[:, 0, 1] = pz - tz - ty * px
    m[:, 0, 2] = -py - tz * px + ty
    m[:, 1, 0] = tz - pz - tx * py
    m[:, 1, 1] = tz * pz + 1 + tx * px
    m[:, 1, 2] = -tz * py + px - tx
    m[:, 2, 0] = -ty - tx * pz + py
    m[:, 2, 1] = -ty * pz + tx - px
    m[:, 2, 2] = ty * py + tx * px + 1
    return m


def _apply(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """M v row by row (MUSEN's CMatrix3 * CVector3)."""
    out = np.empty_like(v)
    for row in range(3):
        out[:, row] = m[:, row, 0] * v[:, 0] + m[:, row, 1] * v[:, 1] + m[:, row, 2] * v[:, 2]
    return out


def _breaks(strain, s1, s2, t1, t2, sigma, tau, mode: int) -> np.ndarray:
    if mode == 1:
        return (s1 + s2 >= sigma) | (t1 + t2 >= tau)
    if mode == 2:
        return (s1 >= sigma) | ((s2 >= sigma) & (strain > 0)) | (t1 >= tau) | (t2 >= tau)
    return np.zeros(len(strain), dtype=bool)


def musen_bond_forces(
    i_left: np.ndarray,
    i_right: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    omega: np.ndarray,
    state: MusenBondState,
    c: MusenBondCoefficients,
    dt: float,
    increment: bool = True,
) -> MusenBondResult:
    """MUSEN's elastic bond between spheres ``i_left`` (lower index) and ``i_right``.

    ``x``, ``v``, ``omega``: positions [m], velocities [m/s] and angular velocities
    [rad/s] of all spheres; ``state`` and ``c`` per bond, in the order of the index
    arrays; ``dt`` [s]. With ``increment`` the history is advanced as MUSEN's
    ``CalculateSB`` does (and ``PrevBond`` set to the current bond); without, the forces
    come from the stored history unchanged (a setup evaluation). The breakage rule is
    applied either way; the caller drops the forces of broken bonds. ``state`` is not
    modified: the new history is ``result.state``.
    """
    w_left, w_right = omega[i_left], omega[i_right]
    rel_w = w_left - w_right
    bond = x[i_left] - x[i_right]
    dist = _length(bond)
    r_ac = bond * 0.5
    sum_w = w_left + w_right
    rel_v = v[i_left] - v[i_right] - cross(sum_w, r_ac)
    n = bond / dist[:, None]

    length0 = c.initial_length
    e, g = c.youngs_modulus, c.shear_modulus
    area, inertia = c.area, c.inertia
    strain = (dist - length0) / length0
    f_normal = n * (-1 * area * e * strain)[:, None]

    if increment:
        t = cross(state.prev_bond, bond)
        phi = n * (_dot(sum_w, n) * dt * 0.5)[:, None]
        m = _matrix(t, phi)
        v_n = n * _dot(n, rel_v)[:, None]
        v_t = rel_v - v_n
        w_n = n * _dot(n, rel_w)[:, None]
        w_t = rel_w - w_n
        overlap = _apply(m, state.tangential_overlap) - v_t * dt
        m_normal = _apply(m, state.normal_moment) - w_n * (dt * 2 * inertia * g / length0)[:, None]
        m_tangential = _apply(m, state.tangential_moment) - w_t * (dt * e * inertia / length0)[:, None]
        new_state = MusenBondState(overlap, m_normal, m_tangential, bond.copy())
    else:
        new_state = MusenBondState(*(getattr(state, k).copy() for k in state.__dataclass_fields__))
        overlap, m_normal, m_tangential = new_state.tangential_overlap, new_state.normal_moment, \
            new_state.tangential_moment

    f_tangential = overlap * (g * area / length0)[:, None]
    total = f_normal + f_tangential
    unsym = cross(r_ac, f_tangential)

    force_length = _length(f_normal)
    force_length = np.where(strain <= 0, -force_length, force_length)
    s1 = force_length / area
    s2 = _length(m_tangential) * c.diameter / (2.0 * inertia)
    t1 = _length(f_tangential) / area
    t2 = _length(m_normal) * c.diameter / (4.0 * inertia)
    broken = _breaks(strain, s1, s2, t1, t2, c.normal_strength, c.tangential_strength, c.consider_breakage)

    return MusenBondResult(
        force_on_left=total,
        torque_on_left=m_normal + m_tangential - unsym,
        torque_on_right=-(m_normal + m_tangential + unsym),
        normal_force=f_normal, tangential_force=f_tangential, unsym_moment=unsym, strain=strain,
        normal_stress=s1, bending_stress=s2, shear_stress=t1, torsion_stress=t2, broken=broken, state=new_state,
    )


def musen_bond_energy(i_left: np.ndarray, i_right: np.ndarray, x: np.ndarray, state: MusenBondState,
                      c: MusenBondCoefficients) -> np.ndarray:
    """Elastic energy of each bond [J]: ``0.5 E A/L0 (d - L0)^2 + 0.5 |F_t|^2/(G A/L0)
    + 0.5 |M_n|^2/(2 G I/L0) + 0.5 |M_t|^2/(E I/L0)`` from the stored history."""
    bond = x[i_left] - x[i_right]
    stretch = _length(bond) - c.initial_length
    k_n = c.youngs_modulus * c.area / c.initial_length
    k_s = c.shear_modulus * c.area / c.initial_length
    k_t = 2 * c.shear_modulus * c.inertia / c.initial_length
    k_b = c.youngs_modulus * c.inertia / c.initial_length
    f_t = state.tangential_overlap * k_s[:, None]
    return 0.5 * (k_n * stretch**2 + _dot(f_t, f_t) / k_s + _dot(state.normal_moment, state.normal_moment) / k_t
                  + _dot(state.tangential_moment, state.tangential_moment) / k_b)
