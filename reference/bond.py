"""Solid bonds: LAMMPS's ``bpm/rotational`` (Wang 2009; Wang and Mora 2009), vectorised.

Each bond keeps its reference length r0 and reference direction (from the sphere with the
higher index to the one with the lower, fixed at the first force evaluation). From the
current positions and orientations it computes the normal force ``Kr (r - r0)``, the shear
force and torque from the tilt ``gamma`` of the bond in the second sphere's frame, the
bending and twisting torques from the relative rotation (angles ``theta``, ``psi``), and
damping of the four relative motions. It breaks, before acting, by one of two rules:

``"sum"`` (LAMMPS's own): ``Fr/Fcr + |Fs|/Fcs + |Tb|/Tcb + |Tt|/Tct >= 1`` (negative sums
count as 0);
``"musen"`` (MUSEN's ``ModelSBElastic``, the paper's engine): ``Fr/Fcr + |Tb|/Tcb >= 1``
(normal stress with bending; ``Fr`` < 0 in compression offsets the bending) *or*
``|Fs|/Fcs + |Tt|/Tct >= 1`` (shear stress with twisting), each checked on its own.
SI units throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reference import quaternion as quat

SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class BondCoefficients:
    """Per-bond arrays: stiffnesses Kr, Ks [N/m], Kt, Kb [N m/rad]; limits Fcr, Fcs [N],
    Tct, Tcb [N m]; damping gn, gs [N s/m], gr [N s], gt [N m s]."""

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

    def subset(self, keep: np.ndarray) -> "BondCoefficients":
        return BondCoefficients(**{k: getattr(self, k)[keep] for k in self.__dataclass_fields__})


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.sqrt(_dot(v, v))
    return v / np.where(length > 0, length, 1.0)[:, None]


def _acos(c: np.ndarray) -> np.ndarray:
    return np.arccos(np.clip(c, -1.0, 1.0))


@dataclass
class BondResult:
    force_on_2: np.ndarray  # force on the second sphere (the first gets minus it) [N]
    torque_on_2: np.ndarray  # [N m]
    torque_on_1: np.ndarray  # [N m]
    breaking: np.ndarray  # the breakage sum B [-]
    normal_ratio: np.ndarray  # Fr/Fcr + |Tb|/Tcb: MUSEN's normal criterion [-]
    shear_ratio: np.ndarray  # |Fs|/Fcs + |Tt|/Tct: MUSEN's shear criterion [-]
    normal: np.ndarray  # Fr [N], tension positive
    shear: np.ndarray  # |Fs| [N]
    bending: np.ndarray  # |Tb| [N m]
    twisting: np.ndarray  # |Tt| [N m]


def bond_forces(
    i1: np.ndarray,
    i2: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    omega: np.ndarray,
    q: np.ndarray,
    r0_length: np.ndarray,
    r0_unit: np.ndarray,
    c: BondCoefficients,
) -> BondResult:
    """Forces of bonds between spheres i1 (lower index) and i2 (higher index)."""
    r0 = r0_unit * r0_length[:, None]
    r = x[i1] - x[i2]
    r_mag = np.sqrt(_dot(r, r))
    r_inv = 1.0 / r_mag
    rhat = r * r_inv[:, None]
    q1, q2 = q[i1], q[i2]
    q2inv = quat.conjugate(q2)

    # Normal force along the bond, in the frame of sphere 2.
    rb = quat.rotate(q2inv, r)
    fr = c.kr * (r_mag - r0_length)
    f_rot = (fr * r_inv)[:, None] * rb

    # Shear from the tilt gamma of the bond against its reference direction.
    gamma = _acos(_dot(r0, rb) * r_inv * (1.0 / r0_length))
    s = _unit(quat.cross(rb, quat.cross(rb, r0)))
    fs = (c.ks * r_mag * gamma)[:, None] * s
    t = _unit(quat.cross(r0, rb))
    ts = (0.5 * r_mag * c.ks * r_mag * gamma)[:, None] * t

    # Relative rotation in the bond frame (X'Y'Z' decomposition of Wang and Mora).
    mq = np.zeros((len(r_mag), 4))
    mq[:, 0] = SQRT2 * 0.5 * np.sqrt(np.maximum(0.0, r_mag + rb[:, 2]) * r_inv)
    rho = np.sqrt(rb[:, 0] ** 2 + rb[:, 1] ** 2)
    m = -SQRT2 * 0.5 / np.where(rho != 0, rho, 1.0) * np.sqrt(np.maximum(0.0, r_mag - rb[:, 2]) * r_inv)
    mq[:, 1] = np.where(rho != 0, m * rb[:, 1], 0.0)
    mq[:, 2] = np.where(rho != 0, -m * rb[:, 0], 0.0)
    q21 = quat.multiply(quat.multiply(quat.conjugate(mq), quat.multiply(q2inv, q1)), mq)
    w, qx, qy, qz = q21[:, 0], q21[:, 1], q21[:, 2], q21[:, 3]
    out_plane = np.sqrt(w * w + qz * qz)
    psi = np.where(out_plane != 0, 2.0 * _acos(w / np.where(out_plane != 0, out_plane, 1.0)), 0.0)
    psi = np.where(qz < 0, -psi, psi)
    psi = np.where(qz == 0, 0.0, psi)
    theta = _acos(w * w - qx * qx - qy * qy + qz * qz)
    mo, mi = w * w + qz * qz, qx * qx + qy * qy
    both = np.sqrt(np.where((mo * mi) > 0, mo * mi, 1.0))
    root_mi = np.sqrt(np.where(mi > 0, mi, 1.0))
    cos_phi = np.where(mi == 0, 0.0, np.where(mo == 0, qy / root_mi, (qx * qz + w * qy) / both))
    sin_phi = np.where(mi == 0, 0.0, np.where(mo == 0, -qx / root_mi, (qy * qz - w * qx) / both))
    zero = np.zeros_like(theta)
    tbp = np.stack([-c.kb * theta * sin_phi, c.kb * theta * cos_phi, zero], axis=1)
    ttp = np.stack([zero, zero, c.kt * psi], axis=1)
    fsp = np.stack([-0.5 * c.ks * r_mag * theta * cos_phi, -0.5 * c.ks * r_mag * theta * sin_phi, zero], axis=1)
    tsp = np.stack([0.25 * c.ks * r_mag**2 * theta * sin_phi, -0.25 * c.ks * r_mag**2 * theta * cos_phi, zero], axis=1)
    fs = fs + quat.rotate(mq, fsp)
    ts = ts + quat.rotate(mq, tsp)
    tb = quat.rotate(mq, tbp)
    tt = quat.rotate(mq, ttp)
    f_rot = f_rot + fs
    force_on_2 = quat.rotate(q2, f_rot)
    torque_on_2 = quat.rotate(q2, ts + tt + tb)
    torque_on_1 = quat.rotate(q2, ts - tt - tb)

    fs_mag = np.sqrt(_dot(fs, fs))
    tb_mag = np.sqrt(_dot(tb, tb))
    tt_mag = np.sqrt(_dot(tt, tt))
    normal_ratio = fr / c.fcr + tb_mag / c.tcb
    shear_ratio = fs_mag / c.fcs + tt_mag / c.tct
    breaking = np.maximum(0.0, normal_ratio + shear_ratio)

    # Damping of the relative normal, sliding, rolling and twisting motions.
    v1, v2, w1, w2 = v[i1], v[i2], omega[i1], omega[i2]
    vn1 = _dot(v1, rhat)[:, None] * rhat
    vn2 = _dot(v2, rhat)[:, None] * rhat
    force_on_2 = force_on_2 + c.gn[:, None] * (vn1 - vn2)
    tmp = 0.5 * ((v2 - vn2) - (v1 - vn1))
    s1 = -0.5 * quat.cross(w1, r) - tmp
    s2 = 0.5 * quat.cross(w2, r) + tmp
    slide = c.gs[:, None] * (s1 - s2)
    force_on_2 = force_on_2 + slide
    td = 0.5 * quat.cross(r, slide)
    torque_on_2 = torque_on_2 + td
    torque_on_1 = torque_on_1 + td
    vroll = quat.cross(w1, rhat) - quat.cross(w2, rhat)
    td = 0.5 * c.gr[:, None] * quat.cross(r, vroll)
    torque_on_2 = torque_on_2 + td
    torque_on_1 = torque_on_1 - td
    td = 0.5 * c.gt[:, None] * (_dot(w1, rhat)[:, None] * rhat - _dot(w2, rhat)[:, None] * rhat)
    torque_on_2 = torque_on_2 + td
    torque_on_1 = torque_on_1 - td
    return BondResult(force_on_2, torque_on_2, torque_on_1, breaking, normal_ratio, shear_ratio, fr, fs_mag, tb_mag,
                      tt_mag)


BREAKAGE_RULES = ("sum", "musen")


def breaks(result: BondResult, rule: str = "sum") -> np.ndarray:
    """Which bonds break by ``rule`` (see the module docstring)."""
    if rule == "sum":
        return result.breaking >= 1.0
    if rule == "musen":
        return (result.normal_ratio >= 1.0) | (result.shear_ratio >= 1.0)
    raise ValueError(f"unknown breakage rule {rule!r} (one of {', '.join(BREAKAGE_RULES)})")
