"""Hertz-Mindlin contacts with restitution damping, rolling and twisting resistance.

One function evaluates any number of contacts at once: sphere-sphere pairs or sphere-wall
contacts (a wall is a partner of radius 0, at rest or moving, with no spin). The
equations are those of LAMMPS's ``pair granular`` with ``hertz/material E e nu tangential
mindlin NULL x_t mu rolling sds k_r g_r mu_r [twisting marshall] damping
coeff_restitution``, written out in ``docs/model.md``. SI units.

History per contact, 7 numbers: tangential displacement (3, m), rolling displacement
(3, m), twist angle (1, rad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reference.quaternion import cross

EPSILON = 1e-10
HISTORY = 7


@dataclass(frozen=True)
class ContactModel:
    """Coefficients of one kind of contact (pair or wall), SI units.

    ``kn``: Hertz prefactor (4/3) E* [Pa]; ``kt``: Mindlin prefactor 8 G* [Pa];
    ``damping``: the restitution factor -sqrt(5) ln e / sqrt(pi^2 + ln^2 e) [-];
    ``mu``: sliding friction; ``k_roll`` [N/m], ``gamma_roll`` [N s/m], ``mu_roll``;
    ``tangential_damping``: the tangential (and twisting) damping as a multiple of the
    normal one (mindlin's second coefficient); ``twisting``: Marshall's twisting
    resistance on (off: twisting is free, as in MUSEN's Hertz-Mindlin).
    """

    kn: float
    kt: float
    damping: float
    mu: float
    k_roll: float
    gamma_roll: float
    mu_roll: float
    tangential_damping: float = 1.0
    twisting: bool = True

    @classmethod
    def from_material(cls, youngs_modulus: float, poisson_ratio: float, restitution: float, mu: float,
                      k_roll: float, gamma_roll: float, mu_roll: float, tangential_damping: float = 1.0,
                      twisting: bool = True) -> "ContactModel":
        """Two bodies of one material: E* = E / (2 (1 - nu^2)), G* = E / (4 (2 - nu)(1 + nu))."""
        e_star = youngs_modulus / (2.0 * (1.0 - poisson_ratio**2))
        g_star = youngs_modulus / (4.0 * (2.0 - poisson_ratio) * (1.0 + poisson_ratio))
        log_e = math.log(restitution)
        damping = -math.sqrt(1.5) * 2.0 * math.sqrt(5.0 / 6.0) * log_e / math.sqrt(math.pi**2 + log_e**2)
        return cls(4.0 / 3.0 * e_star, 8.0 * g_star, damping, mu, k_roll, gamma_roll, mu_roll,
                   tangential_damping, twisting)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _rotate_rescale(h: np.ndarray, n: np.ndarray, do: np.ndarray) -> np.ndarray:
    """Project the history onto the tangent plane and restore its length (where ``do``)."""
    magnitude = np.sqrt(_dot(h, h))
    projected = h - _dot(h, n)[:, None] * n
    plen = np.sqrt(_dot(projected, projected))
    scale = np.divide(magnitude, plen, out=np.zeros_like(plen), where=plen > 0)
    return np.where(do[:, None], projected * scale[:, None], h)


@dataclass
class ContactResult:
    force: np.ndarray  # on sphere i [N]
    torque_i: np.ndarray  # [N m]
    torque_j: np.ndarray  # [N m] (zero for walls)
    history: np.ndarray
    normal_force: np.ndarray  # Fntot [N]


def contact_forces(
    dx: np.ndarray,
    r: np.ndarray,
    rad_i: np.ndarray,
    rad_j: np.ndarray,
    v_i: np.ndarray,
    v_j: np.ndarray,
    w_i: np.ndarray,
    w_j: np.ndarray,
    meff: np.ndarray,
    history: np.ndarray,
    model: ContactModel,
    dt: float,
    update_history: bool,
    pair: bool,
) -> ContactResult:
    """Forces of touching contacts (the caller keeps only those with r < radsum).

    ``dx`` points from the partner (or wall) to sphere i, ``r = |dx|``; for a wall
    ``rad_j = 0``, ``v_j`` is the wall velocity and ``w_j = 0``.
    """
    radsum = rad_i + rad_j
    reff = rad_i * rad_j / radsum if pair else rad_i
    delta = radsum - r
    n = dx * (1.0 / r)[:, None]
    vr = v_i - v_j
    vnnr = _dot(vr, n)
    vt = vr - vnnr[:, None] * n
    wr = rad_i[:, None] * w_i + (rad_j[:, None] * w_j if pair else 0.0)
    vtr = vt - cross(wr, n)
    a = np.sqrt(delta * reff)

    # Normal: Hertz with the restitution damping of LAMMPS's coeff_restitution.
    f_normal = model.kn * a * delta
    stiffness = np.maximum(0.0, np.divide(meff * f_normal, delta, out=np.zeros_like(delta), where=delta > 0))
    damp = model.damping * np.sqrt(stiffness)
    fn_total = f_normal - damp * vnnr
    fn_crit = np.abs(fn_total)

    # Tangential: Mindlin spring k_t a on the accumulated displacement, Coulomb cap.
    h = history[:, 0:3].copy()
    fs_crit = model.mu * fn_crit
    ks = model.kt * a
    if update_history:
        h = _rotate_rescale(h, n, np.abs(_dot(h, n)) * ks > EPSILON * fs_crit)
        h = h + dt * vtr
    damp_t = model.tangential_damping * damp  # mindlin: x_t times the normal prefactor
    fdamp = -damp_t[:, None] * vtr
    fs = -ks[:, None] * h + fdamp
    fs_mag = np.sqrt(_dot(fs, fs))
    slip = fs_mag > fs_crit
    h_len = np.sqrt(_dot(h, h))
    scale = np.divide(fs_crit, fs_mag, out=np.zeros_like(fs_mag), where=fs_mag > 0)
    scaled = fs * scale[:, None]
    h_slip = -(scaled - fdamp) / np.where(ks > 0, ks, 1.0)[:, None]
    stuck_zero = slip & (h_len == 0.0)
    fs = np.where((slip & ~stuck_zero)[:, None], scaled, fs)
    fs = np.where(stuck_zero[:, None], 0.0, fs)
    h = np.where((slip & ~stuck_zero)[:, None], h_slip, h)

    force = fn_total[:, None] * n + fs
    tq = -cross(n, fs)
    if pair:
        torque_i = tq * (rad_i - 0.5 * delta)[:, None]
        torque_j = tq * (rad_j - 0.5 * delta)[:, None]
    else:
        torque_i = tq * rad_i[:, None]
        torque_j = np.zeros_like(tq)

    # Rolling: spring-dashpot-slider on the rolling displacement, torque R* n x F_roll.
    relrot = w_i - w_j
    vrl = reff[:, None] * cross(relrot, n)
    fr_crit = model.mu_roll * fn_crit
    hr = history[:, 3:6].copy()
    if update_history:
        hr = _rotate_rescale(hr, n, np.abs(_dot(hr, n)) * model.k_roll > EPSILON * fr_crit)
        hr = hr + dt * vrl
    fr = -model.k_roll * hr - model.gamma_roll * vrl
    fr_mag = np.sqrt(_dot(fr, fr))
    rslip = fr_mag > fr_crit
    hr_len = np.sqrt(_dot(hr, hr))
    ratio = np.divide(fr_crit, fr_mag, out=np.zeros_like(fr_mag), where=fr_mag > 0)
    hr_slip = -(fr_crit / (model.k_roll * np.where(fr_mag > 0, fr_mag, 1.0)))[:, None] * fr \
        - (model.gamma_roll / model.k_roll) * vrl
    rzero = rslip & (hr_len == 0.0)
    hr_new = np.where((rslip & ~rzero)[:, None], hr_slip, hr)
    fr = np.where((rslip & ~rzero)[:, None], fr * ratio[:, None], fr)
    fr = np.where(rzero[:, None], 0.0, fr)
    torque_roll = reff[:, None] * cross(n, fr)
    torque_i = torque_i + torque_roll
    if pair:
        torque_j = torque_j - torque_roll

    # Twisting (Marshall): spring 0.5 k_t a^2, damping 0.5 eta_t a^2, cap (2/3) mu a Fn.
    twist_rate = _dot(relrot, n) if model.twisting else np.zeros_like(a)
    k_twist = 0.5 * model.kt * a * a
    d_twist = 0.5 * damp_t * a * a
    mu_twist = 2.0 / 3.0 * model.mu * a
    ht = history[:, 6].copy()
    if update_history:
        ht = ht + twist_rate * dt
    mt = -k_twist * ht - d_twist * twist_rate
    sign = np.sign(twist_rate)
    mt_crit = mu_twist * fn_crit
    tslip = np.abs(mt) > mt_crit
    ht = np.where(tslip, (mt_crit * sign - d_twist * twist_rate) / np.where(k_twist > 0, k_twist, 1.0), ht)
    mt = np.where(tslip, -mt_crit * sign, mt)
    torque_i = torque_i + mt[:, None] * n
    if pair:
        torque_j = torque_j - mt[:, None] * n

    new_history = np.empty_like(history)
    new_history[:, 0:3] = h
    # LAMMPS writes the rolling history back only when it updates histories.
    new_history[:, 3:6] = hr_new if update_history else history[:, 3:6]
    new_history[:, 6] = ht
    return ContactResult(force, torque_i, torque_j, new_history, fn_total)


def hertz_energy(model: ContactModel, delta: np.ndarray, reff: np.ndarray) -> np.ndarray:
    """Elastic energy of Hertz contacts [J]: the integral of kn sqrt(R* d) d, (2/5) kn sqrt(R*) d^(5/2)."""
    return 0.4 * model.kn * np.sqrt(reff) * np.clip(delta, 0.0, None) ** 2.5


def hertz_elastic_force(model: ContactModel, delta: np.ndarray, reff: np.ndarray) -> np.ndarray:
    """Elastic Hertz normal force [N], ``kn sqrt(R* delta) delta`` with ``kn = (4/3) E*``:
    MUSEN's ``(2/3) delta Kn``, ``Kn = 2 E* sqrt(R* delta)``, without damping."""
    return model.kn * np.sqrt(delta * reff) * delta


def musen_rolling_torque(omega: np.ndarray, radius: np.ndarray, normal_load: np.ndarray,
                         rolling_friction: float) -> np.ndarray:
    """MUSEN's rolling resistance (its Hertz-Mindlin models) summed over each sphere's contacts.

    Every contact of sphere i gives ``-mu_r |Fn_el| r_i omega_i/|omega_i|``, with the sphere's
    own angular velocity [rad/s], where omega_i is significant (a component above 1e-100);
    ``normal_load`` [N] is the sum of the elastic normal forces of its contacts and
    ``rolling_friction`` mu_r [-]. Returns (n, 3) torques [N m].
    """
    significant = np.any(np.abs(omega) > 1e-100, axis=1)
    w_len = np.sqrt(np.einsum("ij,ij->i", omega, omega))
    scale = np.divide(-rolling_friction * normal_load * radius, w_len, out=np.zeros_like(w_len), where=significant)
    return omega * scale[:, None]
