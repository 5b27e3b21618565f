"""MUSEN's bond breakage rule on top of LAMMPS's ``bpm/rotational`` bonds.

MUSEN's elastic solid bond (``ModelSBElastic``, ``CONSIDER_BREAKAGE 1``) breaks when either
of two criteria is met:

    normal:  s_n |F_n|/A + |M_b| R_B/I >= sigma      (s_n = -1 in compression)
    shear:   |F_s|/A + |M_t| R_B/J >= tau

LAMMPS's ``bpm/rotational`` breaks when one linear sum of four ratios reaches 1,
``F_r/F_cr + |F_s|/F_cs + |T_b|/T_cb + |T_t|/T_ct`` (``F_r`` < 0 in compression). With the
shear limits out of reach (``F_cs``, ``T_ct`` = :data:`NEVER`) that sum *is* MUSEN's normal
criterion, checked by LAMMPS on every step. The shear criterion is checked here, by the
driver, every few steps: from the gathered positions and orientation quaternions it
rebuilds each intact bond's shear force and twisting torque exactly as ``bpm/rotational``
computes them (Wang 2009; Wang and Mora 2009), and a bond whose shear ratio reaches 1 gets
limits so small (:data:`AT_ONCE`) that LAMMPS breaks it on the next force evaluation,
through its own bookkeeping (``store/local`` record, bond counts).

``docs/compression.md`` compares this with the other ways the wheel allows. SI units.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wrapper.errors import DataError
from wrapper.fileio import fmt, write_text_atomic

#: A limit [N or N m] that no bond load reaches: the shear terms of the LAMMPS sum vanish.
NEVER = 1e300
#: A limit that any load exceeds: LAMMPS breaks the bond at its next force evaluation.
AT_ONCE = 1e-200
RULE_CSV = "shear_rule.csv"
#: LAMMPS's order of a ``bond_coeff`` row of ``bpm/rotational``.
COEFF_COLUMNS = ("kr", "ks", "kt", "kb", "fcr", "fcs", "tct", "tcb", "gn", "gs", "gr", "gt")
RULE_COLUMNS = ("type", "i", "j", "x0", "y0", "z0", *COEFF_COLUMNS)


@dataclass(frozen=True)
class ShearRule:
    """What the driver needs to apply MUSEN's shear criterion (arrays of length m).

    ``bond_type`` is the LAMMPS bond type (one per bond), ``lower`` and ``upper`` the atom
    ids - 1 with ``lower < upper`` (LAMMPS orders a bond by atom tag), ``r0`` (m, 3) the
    reference bond vector ``x[lower] - x[upper]`` at the start [m], ``coeffs`` (m, 12) the
    bond's ``bond_coeff`` values in LAMMPS's order (:data:`COEFF_COLUMNS`) with the true
    shear and twisting limits ``fcs`` [N] = tau A and ``tct`` [N m] = tau J / R_B (the
    deck itself carries :data:`NEVER` there).
    """

    bond_type: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    r0: np.ndarray
    coeffs: np.ndarray

    def __len__(self) -> int:
        return len(self.bond_type)

    def column(self, name: str) -> np.ndarray:
        return self.coeffs[:, COEFF_COLUMNS.index(name)]

    def break_command(self, k: int) -> str:
        """The ``bond_coeff`` command that makes LAMMPS break bond k on its next step."""
        row = self.coeffs[k].copy()
        row[[COEFF_COLUMNS.index("fcs"), COEFF_COLUMNS.index("tct")]] = AT_ONCE
        return f"bond_coeff {int(self.bond_type[k])} " + " ".join(fmt(float(v)) for v in row)

    def write(self, folder: Path) -> None:
        lines = [",".join(RULE_COLUMNS)]
        for k in range(len(self)):
            ids = (int(self.bond_type[k]), int(self.lower[k]), int(self.upper[k]))
            values = (*self.r0[k], *self.coeffs[k])
            lines.append(",".join([*map(str, ids), *(fmt(float(v)) for v in values)]))
        write_text_atomic(Path(folder) / RULE_CSV, "\n".join(lines) + "\n")

    @classmethod
    def read(cls, folder: Path) -> "ShearRule":
        path = Path(folder) / RULE_CSV
        try:
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except (OSError, ValueError) as exc:
            raise DataError(f"{path}: {exc}") from None
        if data.shape[1] != len(RULE_COLUMNS):
            raise DataError(f"{path}: expected the columns {','.join(RULE_COLUMNS)}")
        ints = data[:, :3].astype(np.int64)
        return cls(bond_type=ints[:, 0], lower=ints[:, 1], upper=ints[:, 2], r0=data[:, 3:6].copy(),
                   coeffs=data[:, 6:].copy())


def shear_rule(bonds: np.ndarray, positions: np.ndarray, coeffs: np.ndarray) -> ShearRule:
    """The rule for bonds ``bonds[k] = (i, j)`` of type k + 1 at their initial ``positions``
    [m], with their ``bond_coeff`` rows ``coeffs`` (m, 12) holding the true shear limits."""
    bonds = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
    lower, upper = bonds.min(axis=1), bonds.max(axis=1)
    coeffs = np.array(coeffs, dtype=float).reshape(len(bonds), len(COEFF_COLUMNS))  # a copy
    return ShearRule(bond_type=np.arange(1, len(bonds) + 1), lower=lower, upper=upper,
                     r0=positions[lower] - positions[upper], coeffs=coeffs)


# --- vectors and quaternions as tuples of component arrays (fast for many short vectors) ---
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _product(p, q):
    """Quaternion product p q, quaternions as (w, x, y, z)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw)


def _conj(q):
    return (q[0], -q[1], -q[2], -q[3])


def _turn(q, v):
    """Rotate the vector v by the unit quaternion q."""
    u = q[1:]
    t = tuple(2.0 * c for c in _cross(u, v))
    ut = _cross(u, t)
    return tuple(v[a] + q[0] * t[a] + ut[a] for a in range(3))


def _length(v):
    return np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def shear_ratio(rule: ShearRule, x: np.ndarray, quat: np.ndarray, select: np.ndarray | None = None) -> np.ndarray:
    """MUSEN's shear ratio ``|F_s|/F_cs + |T_t|/T_ct`` of the bonds ``select`` (default all).

    ``x`` (n, 3) [m] and ``quat`` (n, 4) are the current positions and orientations in
    atom-id order. ``F_s`` and ``T_t`` follow ``BondBPMRotational::elastic_forces``: the
    shear force from the tilt ``gamma`` of the bond in the frame of the sphere with the
    higher id plus the part from the bending rotation, the twist ``psi`` of the relative
    rotation about the bond axis.
    """
    k = slice(None) if select is None else np.asarray(select)
    lo, up = rule.lower[k], rule.upper[k]
    # Components as contiguous rows: arithmetic on strided columns is several times slower.
    xt, qt = np.ascontiguousarray(np.asarray(x).T), np.ascontiguousarray(np.asarray(quat).T)
    q1, q2 = tuple(qt[:, lo]), tuple(qt[:, up])
    r = tuple(xt[:, lo] - xt[:, up])
    r0 = tuple(np.ascontiguousarray(rule.r0[k].T))
    ks = rule.column("ks")[k]
    r_len = _length(r)
    rb = _turn(_conj(q2), r)  # the bond in the frame of sphere 2

    cos_gamma = (r0[0] * rb[0] + r0[1] * rb[1] + r0[2] * rb[2]) / (r_len * _length(r0))
    gamma = np.arccos(np.clip(cos_gamma, -1.0, 1.0))
    s = _cross(rb, _cross(rb, r0))
    s_len = _length(s)
    scale = np.divide(ks * r_len * gamma, s_len, out=np.zeros_like(s_len), where=s_len > 0)
    shear = [scale * c for c in s]

    # The rotation mq that takes z to the bond, and the relative rotation in that frame.
    rho = np.hypot(rb[0], rb[1])
    tilt = np.sqrt(0.5 * np.maximum(r_len - rb[2], 0.0) / r_len) / np.where(rho > 0, rho, 1.0)
    zero = np.zeros_like(r_len)
    mq = (np.sqrt(0.5 * np.maximum(r_len + rb[2], 0.0) / r_len),
          np.where(rho > 0, -tilt * rb[1], 0.0), np.where(rho > 0, tilt * rb[0], 0.0), zero)
    w, a, b, c = _product(_product(_conj(mq), _product(_conj(q2), q1)), mq)
    out_sq, in_sq = w * w + c * c, a * a + b * b
    root_out = np.sqrt(np.where(out_sq > 0, out_sq, 1.0))
    psi = np.where((out_sq > 0) & (c != 0), 2.0 * np.arccos(np.clip(w / root_out, -1.0, 1.0)), 0.0)
    theta = np.arccos(np.clip(w * w - a * a - b * b + c * c, -1.0, 1.0))
    both = np.sqrt(np.where(out_sq * in_sq > 0, out_sq * in_sq, 1.0))
    root_in = np.sqrt(np.where(in_sq > 0, in_sq, 1.0))
    cos_phi = np.where(in_sq == 0, 0.0, np.where(out_sq == 0, b / root_in, (a * c + w * b) / both))
    sin_phi = np.where(in_sq == 0, 0.0, np.where(out_sq == 0, -a / root_in, (b * c - w * a) / both))
    half = -0.5 * ks * r_len * theta
    bend = _turn(mq, (half * cos_phi, half * sin_phi, zero))
    total = _length(tuple(shear[a_] + bend[a_] for a_ in range(3)))
    return total / rule.column("fcs")[k] + rule.column("kt")[k] * np.abs(psi) / rule.column("tct")[k]
