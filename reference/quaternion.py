"""Quaternion algebra on (n, 4) arrays of quaternions ``(w, x, y, z)``, scalar first.

The same products LAMMPS's MathExtra uses, written column by column for speed.
"""

from __future__ import annotations

import numpy as np


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a b of (n, 4) arrays."""
    a0, a1, a2, a3 = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    b0, b1, b2, b3 = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
    c = np.empty_like(a)
    c[:, 0] = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
    c[:, 1] = a0 * b1 + b0 * a1 + a2 * b3 - a3 * b2
    c[:, 2] = a0 * b2 + b0 * a2 + a3 * b1 - a1 * b3
    c[:, 3] = a0 * b3 + b0 * a3 + a1 * b2 - a2 * b1
    return c


def conjugate(q: np.ndarray) -> np.ndarray:
    c = -q
    c[:, 0] = q[:, 0]
    return c


def normalize(q: np.ndarray) -> np.ndarray:
    return q * (1.0 / np.sqrt(np.einsum("ij,ij->i", q, q)))[:, None]


def vector_times(w: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(0, w) q: the pure quaternion of the (n, 3) vectors w times q."""
    a0, a1, a2 = w[:, 0], w[:, 1], w[:, 2]
    b0, b1, b2, b3 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    c = np.empty_like(q)
    c[:, 0] = -a0 * b1 - a1 * b2 - a2 * b3
    c[:, 1] = b0 * a0 + a1 * b3 - a2 * b2
    c[:, 2] = b0 * a1 + a2 * b1 - a0 * b3
    c[:, 3] = b0 * a2 + a0 * b2 - a1 * b1
    return c


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays."""
    c = np.empty_like(a)
    c[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    c[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    c[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return c


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The (n, 3) vectors v rotated by the unit quaternions q (the vector part of q v q*),
    as v + 2 w (u x v) + 2 u x (u x v) with q = (w, u)."""
    u = q[:, 1:]
    t = 2.0 * cross(u, v)
    return v + q[:, 0:1] * t + cross(u, t)


def integrate(q: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Advance orientations by dq/dt = (0, omega) q / 2 over dt (Richardson extrapolation).

    A full step and two half steps of the explicit update, combined as 2 q_half - q_full
    and normalised, as ``MathExtra::richardson_sphere`` does (it is called with dt/2 and
    no factor 1/2 in the product).
    """
    dtq = 0.5 * dt
    wq = vector_times(omega, q)
    q_full = normalize(q + dtq * wq)
    q_half = normalize(q + 0.5 * dtq * wq)
    wq = vector_times(omega, q_half)
    q_half = normalize(q_half + 0.5 * dtq * wq)
    return normalize(2.0 * q_half - q_full)
