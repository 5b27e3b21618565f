"""MUSEN's Hertz-Mindlin contact law, particle-particle and particle-wall, vectorised over contacts.

Written from MUSEN's C++ (``CModelPPHertzMindlin::CalculatePP``,
``CModelPWHertzMindlin::CalculatePW``, ``CSimplifiedScene::CalculateInteractionProperty``,
``CCollisionsCalculator::CheckPPCollision`` and ``IsSphereIntersectTriangle``), operation for
operation and in the C++'s order of evaluation, so that a LAMMPS implementation of the same
law can be compared with it to round-off. C++ evaluates ``a * b * c`` as ``(a * b) * c``;
``u * v`` of two vectors is the cross product ``u x v``; ``DotProduct(u, v)`` is
``(u_x v_x + u_y v_y) + u_z v_z``; ``Length`` is ``sqrt((x x + y y) + z z)``; a vector is
*significant* when one of its components exceeds 1e-100 in magnitude. MUSEN's names are in
brackets.

**Interaction properties** (:class:`MusenInteraction`, from two materials E_i [Pa], nu_i):
``E* = 1/((1 - nu_1^2)/E_1 + (1 - nu_2^2)/E_2)``, ``G_i = E_i/(2 (1 + nu_i))``,
``G* = 1/((2 - nu_1)/G_1 + (2 - nu_2)/G_2)``, ``alpha = ln e/sqrt(pi^2 + ln^2 e)`` (e the
restitution coefficient), ``mu_s`` [SlidingFriction], ``mu_r`` [RollingFriction];
``c = 2 sqrt(5/6)`` [_2_SQRT_5_6].

**Particle-particle** (:func:`musen_pp_forces`), src the sphere with the lower index, dst the
other; ``d = x_dst - x_src`` [vContactVector], overlap ``delta = r_src + r_dst - |d|``,
``R* = r_src r_dst/(r_src + r_dst)``, ``m* = m_src m_dst/(m_src + m_dst)``
(:func:`musen_pp_geometry`):

- ``rc1 = d (r1/(r1 + r2))``, ``rc2 = d (-r2/(r1 + r2))``, ``n = d/|d|``;
- ``v_rel = (v2 + w2 x rc2) - (v1 + w1 x rc1)``, ``v_n = n . v_rel`` [normRelVelLen],
  ``v_t = v_rel - v_n n``;
- ``a = sqrt(R* delta)``, ``Kn = 2 E* a``; elastic ``Fc = -delta Kn 2/3`` (negative: along
  ``n`` it pushes src away from dst), damping ``Fd = -c alpha v_n sqrt(Kn m*)``; the normal
  force ``n (Fc + Fd)`` (attractive at the end of a damped contact: nothing clips it);
- the stored tangential overlap ``u`` rotated into the contact plane,
  ``u' = u - n (n . u)``, rescaled to ``|u|`` when ``u'`` is significant; the trial overlap
  ``u_trial = u' + v_t dt``; ``Kt = 8 G* a``; shear ``Kt u_trial``, damping
  ``-c alpha sqrt(Kt m*) v_t``;
- sliding when ``|Kt u_trial| > mu_s |Fc + Fd|``: ``F_t = Kt u_trial mu_s |Fc + Fd|/|Kt u_trial|``
  and ``u = F_t/Kt`` (no tangential damping); else ``F_t = Kt u_trial + damping``, ``u = u_trial``;
- rolling ``M_ri = w_i (-mu_r |Fc| r_i/|w_i|)`` for each sphere whose ``w_i`` is significant;
- src gets ``F = n (Fc + Fd) + F_t`` and ``M1 = (n x F_t) r1 + M_r1``, dst gets ``-F`` and
  ``M2 = (n x F_t) r2 + M_r2``.

**Particle-wall** (:func:`musen_pw_forces`), ``n`` the wall's unit normal (pointing to the
spheres' side), ``p`` the contact point (:func:`musen_plane_contacts`: the centre's
projection onto the plane):

- ``rc = x - p``, ``n_rc = rc/|rc|``, ``delta = r - |rc|``, in contact when ``delta > 0``;
- ``v_rel = (v - v_wall) + 0 + (n_rc x w) r`` (the 0 is MUSEN's rotational wall velocity;
  walls here do not rotate), ``v_n = n . v_rel``, ``v_t = v_rel - v_n n``;
- ``a = sqrt(r delta)``, ``Kn = 2 E* a``, ``Fc = 2/3 delta Kn |n_rc . n|`` (positive),
  ``Fd = c alpha v_n sqrt(Kn m)`` with the sphere's mass m;
- ``u`` rotated and rescaled as above, ``u_trial = u' + v_t dt``, ``Kt = 8 G* a``, shear
  ``-Kt u_trial``, damping ``c alpha sqrt(Kt m) v_t``; sliding as above with
  ``u = F_t/(-Kt)``;
- rolling ``M_r = w (-mu_r |Fc| r/|w|)`` if ``w`` is significant;
- the sphere gets ``F = n (Fc + Fd) + F_t`` and ``M = (n x F_t) (-r) + M_r``, the wall ``-F``.

**Energy** (the definitions a LAMMPS port uses too): a contact's elastic energy
``(2/5) |Fc| delta + (1/2) Kt |u|^2`` (u the stored, post-step overlap, Kt at the current
overlap); per force evaluation that advances the history, the dissipated energies
``Fd v_n dt`` (pair; wall ``-Fd v_n dt``), ``F_t,damping . v_t dt`` (pair; wall minus it)
when not sliding, the work of the capped force against the slip ``|F_t| |u_trial - u|``
when sliding (independent of dt; ``(1/2) Kt (|u_trial|^2 - |u|^2)`` would count the step's
``(1/2) Kt |u_trial - u|^2`` as lost too, all of it at mu_s = 0), and
``mu_r |Fc| r_i |w_i| dt`` per sphere with a significant spin. All are >= 0 for
``alpha <= 0`` (0 < e <= 1). :class:`MusenDissipation` keeps their running sums.

SI units throughout: m, kg, s, m/s, rad/s, N, N m, Pa, J.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

TWO_SQRT_5_6 = 1.825741858350553711523232609336  # MUSEN's _2_SQRT_5_6 (MUSENDefinitions.h)
MUSEN_PI = 3.14159265358979323846  # MUSEN's PI (the same double as math.pi)
MIN_SIGNIFICANT_VALUE = 1e-100  # CVector3::IsSignificant


@dataclass(frozen=True)
class MusenInteraction:
    """MUSEN's interaction properties of one pair of materials [SInteractProps], SI units.

    ``youngs_modulus`` E* [Pa] [dEquivYoungModulus], ``shear_modulus`` G* [Pa]
    [dEquivShearModulus], ``restitution`` e [-] (0 < e <= 1) [dRestCoeff],
    ``sliding_friction`` mu_s [-] [dSlidingFriction], ``rolling_friction`` mu_r [-]
    [dRollingFriction]; ``alpha = ln e/sqrt(pi^2 + ln^2 e)`` [dAlpha] follows from e.
    """

    youngs_modulus: float
    shear_modulus: float
    restitution: float
    sliding_friction: float
    rolling_friction: float
    alpha: float = field(init=False)

    def __post_init__(self) -> None:
        if not 0.0 < self.restitution <= 1.0:
            raise ValueError(f"restitution must lie in (0, 1], not {self.restitution!r}")
        for name in ("youngs_modulus", "shear_modulus"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive, not {getattr(self, name)!r}")
        for name in ("sliding_friction", "rolling_friction"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, not {getattr(self, name)!r}")
        log_e = math.log(self.restitution)
        object.__setattr__(self, "alpha", log_e / math.sqrt(MUSEN_PI * MUSEN_PI + math.pow(log_e, 2)))

    @classmethod
    def from_materials(cls, youngs_modulus_1: float, poisson_ratio_1: float, youngs_modulus_2: float,
                       poisson_ratio_2: float, restitution: float, sliding_friction: float,
                       rolling_friction: float) -> "MusenInteraction":
        """MUSEN's ``CalculateInteractionProperty`` for materials 1 and 2 (E_i [Pa], nu_i [-])."""
        nu1, nu2, e1, e2 = float(poisson_ratio_1), float(poisson_ratio_2), float(youngs_modulus_1), \
            float(youngs_modulus_2)
        g1 = e1 / (2 * (1 + nu1))
        g2 = e2 / (2 * (1 + nu2))
        e_star = 1.0 / ((1 - math.pow(nu1, 2)) / e1 + (1 - math.pow(nu2, 2)) / e2)
        g_star = 1.0 / ((2 - nu1) / g1 + (2 - nu2) / g2)
        return cls(e_star, g_star, float(restitution), float(sliding_friction), float(rolling_friction))


@dataclass
class MusenContactResult:
    """One evaluation of MUSEN's Hertz-Mindlin for k contacts; (k, 3) or (k,) arrays, SI units.

    Pair contacts: ``force`` acts on src (dst gets ``-force``), ``moment_1`` on src,
    ``moment_2`` on dst, ``rolling_torque_1``/``_2`` are their rolling parts. Wall contacts:
    ``force`` and ``moment_1`` act on the sphere (the wall gets ``-force``); ``moment_2`` and
    ``rolling_torque_2`` are zero. The ``*_loss`` arrays are this evaluation's dissipated
    energies [J] (zero for an evaluation that does not advance the history).
    """

    force: np.ndarray  # [vTotalForce] [N]
    moment_1: np.ndarray  # [vResultMoment1] [N m]
    moment_2: np.ndarray  # [N m]
    tang_overlap: np.ndarray  # the stored tangential overlap after this evaluation [vTangOverlap] [m]
    tang_overlap_trial: np.ndarray  # before the sliding cap [m]
    tang_force: np.ndarray  # [vTangForce] [N]
    tang_damping_force: np.ndarray  # zero where sliding [N]
    normal_vector: np.ndarray  # [-]
    overlap: np.ndarray  # [m]
    normal_elastic: np.ndarray  # normContactForceLen (pair: negative, wall: positive) [N]
    normal_damping: np.ndarray  # normDampingForceLen [N]
    normal_velocity: np.ndarray  # normRelVelLen [m/s]
    tang_velocity: np.ndarray  # tangRelVel [m/s]
    kn: np.ndarray  # [N/m]
    kt: np.ndarray  # [N/m]
    sliding: np.ndarray  # bool
    rolling_torque_1: np.ndarray  # [N m]
    rolling_torque_2: np.ndarray  # [N m]
    elastic_energy: np.ndarray  # (2/5)|Fc| delta + (1/2) Kt |u|^2 [J]
    normal_damping_loss: np.ndarray  # [J]
    tangential_damping_loss: np.ndarray  # [J]
    sliding_loss: np.ndarray  # [J]
    rolling_loss: np.ndarray  # [J]


@dataclass
class MusenDissipation:
    """Running sums of the energy MUSEN's contacts dissipated [J], by mechanism."""

    normal_damping: float = 0.0
    tangential_damping: float = 0.0
    sliding: float = 0.0
    rolling: float = 0.0

    def add(self, result: MusenContactResult) -> None:
        """Add one evaluation's losses (all contacts of ``result``)."""
        self.normal_damping += float(result.normal_damping_loss.sum())
        self.tangential_damping += float(result.tangential_damping_loss.sum())
        self.sliding += float(result.sliding_loss.sum())
        self.rolling += float(result.rolling_loss.sum())

    @property
    def total(self) -> float:
        return self.normal_damping + self.tangential_damping + self.sliding + self.rolling


# ---------------------------------------------------------------------------- CVector3 operations
def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """DotProduct: (a_x b_x + a_y b_y) + a_z b_z."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _length(a: np.ndarray) -> np.ndarray:
    """Length: sqrt((x x + y y) + z z)."""
    return np.sqrt(a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1] + a[:, 2] * a[:, 2])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """CVector3 a * b: (a_y b_z - a_z b_y, a_z b_x - a_x b_z, a_x b_y - a_y b_x)."""
    c = np.empty(np.broadcast_shapes(a.shape, b.shape))
    c[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    c[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    c[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return c


def _significant(a: np.ndarray) -> np.ndarray:
    """IsSignificant: some |component| > 1e-100."""
    return np.any(np.abs(a) > MIN_SIGNIFICANT_VALUE, axis=1)


def _normalized(a: np.ndarray) -> np.ndarray:
    """Normalized: each component divided by the length, the zero vector for length 0."""
    length = _length(a)
    safe = np.where(length != 0, length, 1.0)
    return np.where((length != 0)[:, None], a / safe[:, None], 0.0)


def _rotate_overlap(tang_overlap: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The old tangential overlap projected onto the contact plane and rescaled to its old
    length when the projection is significant (MUSEN's tangOverlapRot)."""
    rot = tang_overlap - n * _dot(n, tang_overlap)[:, None]
    rot_len = _length(rot)
    scale = _length(tang_overlap) / np.where(rot_len != 0, rot_len, 1.0)
    return np.where(_significant(rot)[:, None], rot * scale[:, None], rot)


def _rolling(omega: np.ndarray, normal_elastic: np.ndarray, radius: np.ndarray,
             mu_r: float) -> tuple[np.ndarray, np.ndarray]:
    """MUSEN's rolling torque w (-mu_r |Fc| r/|w|) where w is significant, and |w|."""
    w_len = _length(omega)
    factor = -mu_r * np.abs(normal_elastic) * radius / np.where(w_len != 0, w_len, 1.0)
    spinning = _significant(omega)
    return np.where(spinning[:, None], omega * factor[:, None], 0.0), np.where(spinning, w_len, 0.0)


def _as_rows(a, k: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(a, dtype=float), (k, 3))


def _as_values(a, k: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(a, dtype=float), (k,))


# ---------------------------------------------------------------------------- geometry
def musen_pp_geometry(x_src: np.ndarray, x_dst: np.ndarray, radius_src: np.ndarray, radius_dst: np.ndarray,
                      mass_src: np.ndarray, mass_dst: np.ndarray):
    """MUSEN's ``CheckPPCollision`` for candidate pairs (src the lower index).

    Returns ``(contact_vector, overlap, equiv_radius, equiv_mass, touching)``:
    ``d = x_dst - x_src`` [m], ``delta = r_src + r_dst - sqrt(|d|^2)`` [m],
    ``R* = r_src r_dst/(r_src + r_dst)`` [m], ``m* = m_src m_dst/(m_src + m_dst)`` [kg] and
    the contact test ``(r_src + r_dst)^2 > |d|^2``. A pair that stops touching loses its
    collision, and with it its tangential overlap.
    """
    d = np.asarray(x_dst, dtype=float) - np.asarray(x_src, dtype=float)
    r1, r2 = np.asarray(radius_src, dtype=float), np.asarray(radius_dst, dtype=float)
    m1, m2 = np.asarray(mass_src, dtype=float), np.asarray(mass_dst, dtype=float)
    d2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]  # SquaredLength
    touching = (r1 + r2) * (r1 + r2) > d2
    overlap = r1 + r2 - np.sqrt(d2)
    return d, overlap, r1 * r2 / (r1 + r2), m1 * m2 / (m1 + m2), touching


def musen_plane_contacts(x: np.ndarray, radius: np.ndarray, plane_point, plane_normal):
    """Contacts of spheres with an unbounded plane (MUSEN's face contact of a wall).

    ``ppd = (x - p) . n`` (p a point of the plane, n its unit normal, pointing to the
    spheres' side), the contact point ``A = x - n ppd``; a sphere touches the plane when its
    centre lies on the normal's side (``ppd > 0``) and ``r - |x - A| > 0``. Returns
    ``(contact_point, touching)``. (MUSEN's ``IsSphereIntersectTriangle`` also finds spheres
    behind a wall, ``|ppd| < r``; those are no contacts here.)
    """
    x = np.asarray(x, dtype=float)
    k = len(x)
    n = _as_rows(plane_normal, k)
    ppd = _dot(x - _as_rows(plane_point, k), n)
    point = x - n * ppd[:, None]
    touching = (ppd > 0) & (np.asarray(radius, dtype=float) - _length(x - point) > 0)
    return point, touching


# ---------------------------------------------------------------------------- the two laws
def musen_pp_forces(contact_vector: np.ndarray, overlap: np.ndarray, radius_src: np.ndarray,
                    radius_dst: np.ndarray, v_src: np.ndarray, v_dst: np.ndarray, omega_src: np.ndarray,
                    omega_dst: np.ndarray, equiv_radius: np.ndarray, equiv_mass: np.ndarray,
                    tang_overlap: np.ndarray, props: MusenInteraction, dt: float,
                    increment: bool = True) -> MusenContactResult:
    """MUSEN's particle-particle Hertz-Mindlin for k touching pairs.

    Parameters
    ----------
    contact_vector : (k, 3) ``x_dst - x_src`` [m], src the sphere with the lower index.
    overlap : (k,) ``r_src + r_dst - |contact_vector|`` [m], >= 0.
    radius_src, radius_dst : (k,) [m].
    v_src, v_dst, omega_src, omega_dst : (k, 3) velocities [m/s], angular velocities [rad/s].
    equiv_radius, equiv_mass : (k,) R* [m], m* [kg] (:func:`musen_pp_geometry`).
    tang_overlap : (k, 3) the stored tangential overlap [m] (zero for a new contact).
    props : the interaction properties.
    dt : time step [s].
    increment : advance the history as MUSEN does (rotate, add ``v_t dt``, cap) and count
        the losses; without it (a setup evaluation) the stored overlap is used as it is,
        uncapped in the returned history, and the losses are zero.

    Returns
    -------
    MusenContactResult
        ``force``/``moment_1`` on src, ``-force``/``moment_2`` on dst.
    """
    cv = np.asarray(contact_vector, dtype=float)
    k = len(cv)
    delta = _as_values(overlap, k)
    if np.any(delta < 0):
        raise ValueError("musen_pp_forces needs touching pairs (overlap >= 0)")
    r1, r2 = _as_values(radius_src, k), _as_values(radius_dst, k)
    w1, w2 = _as_rows(omega_src, k), _as_rows(omega_dst, k)
    mass = _as_values(equiv_mass, k)
    u_old = _as_rows(tang_overlap, k)

    rc1 = cv * (r1 / (r1 + r2))[:, None]
    rc2 = cv * (-r2 / (r1 + r2))[:, None]
    n = _normalized(cv)

    rel_vel = (_as_rows(v_dst, k) + _cross(w2, rc2)) - (_as_rows(v_src, k) + _cross(w1, rc1))
    vn = _dot(n, rel_vel)
    vt = rel_vel - vn[:, None] * n

    a = np.sqrt(_as_values(equiv_radius, k) * delta)
    kn = 2 * props.youngs_modulus * a
    fc = -delta * kn * 2. / 3.
    fd = -TWO_SQRT_5_6 * props.alpha * vn * np.sqrt(kn * mass)
    normal_force = n * (fc + fd)[:, None]

    if increment:
        u_trial = _rotate_overlap(u_old, n) + vt * dt
    else:
        u_trial = u_old.copy()
    kt = 8 * props.shear_modulus * a
    shear = u_trial * kt[:, None]
    damping = vt * (-TWO_SQRT_5_6 * props.alpha * np.sqrt(kt * mass))[:, None]

    shear_len = _length(shear)
    friction = props.sliding_friction * np.abs(fc + fd)
    sliding = shear_len > friction
    capped = shear * friction[:, None] / np.where(sliding, shear_len, 1.0)[:, None]
    tang_force = np.where(sliding[:, None], capped, shear + damping)
    u_new = np.where(sliding[:, None], capped / np.where(kt != 0, kt, 1.0)[:, None], u_trial)
    if not increment:
        u_new = u_old.copy()
    tang_damping = np.where(sliding[:, None], 0.0, damping)

    roll1, w1_len = _rolling(w1, fc, r1, props.rolling_friction)
    roll2, w2_len = _rolling(w2, fc, r2, props.rolling_friction)

    force = normal_force + tang_force
    n_x_ft = _cross(n, tang_force)
    moment1 = n_x_ft * r1[:, None] + roll1
    moment2 = n_x_ft * r2[:, None] + roll2

    elastic = 0.4 * np.abs(fc) * delta + 0.5 * kt * _dot(u_new, u_new)
    if increment:
        normal_loss = fd * vn * dt
        tangential_loss = _dot(tang_damping, vt) * dt
        slip = u_trial - u_new
        sliding_loss = np.where(sliding, np.sqrt(_dot(tang_force, tang_force)) * np.sqrt(_dot(slip, slip)), 0.0)
        rolling_loss = props.rolling_friction * np.abs(fc) * (r1 * w1_len + r2 * w2_len) * dt
    else:
        normal_loss = tangential_loss = sliding_loss = rolling_loss = np.zeros(k)
    return MusenContactResult(
        force=force, moment_1=moment1, moment_2=moment2, tang_overlap=u_new, tang_overlap_trial=u_trial,
        tang_force=tang_force, tang_damping_force=tang_damping, normal_vector=n, overlap=delta.copy(),
        normal_elastic=fc, normal_damping=fd, normal_velocity=vn, tang_velocity=vt, kn=kn, kt=kt, sliding=sliding,
        rolling_torque_1=roll1, rolling_torque_2=roll2, elastic_energy=elastic, normal_damping_loss=normal_loss,
        tangential_damping_loss=tangential_loss, sliding_loss=sliding_loss, rolling_loss=rolling_loss)


def musen_pw_forces(x: np.ndarray, contact_point: np.ndarray, radius: np.ndarray, mass: np.ndarray,
                    v: np.ndarray, omega: np.ndarray, wall_velocity, wall_normal, tang_overlap: np.ndarray,
                    props: MusenInteraction, dt: float, increment: bool = True) -> MusenContactResult:
    """MUSEN's particle-wall Hertz-Mindlin for k spheres touching a (non-rotating) wall.

    Parameters
    ----------
    x : (k, 3) sphere centres [m].
    contact_point : (k, 3) the contact points on the wall [m] (:func:`musen_plane_contacts`);
        ``r - |x - contact_point|`` must be >= 0.
    radius, mass : (k,) [m], [kg]: the contact's equivalent radius and mass are the sphere's.
    v, omega : (k, 3) [m/s], [rad/s].
    wall_velocity : (3,) or (k, 3) the wall's translation velocity [m/s].
    wall_normal : (3,) or (k, 3) the wall's unit normal, pointing to the spheres' side.
    tang_overlap : (k, 3) the stored tangential overlap [m] (zero for a new contact).
    props, dt, increment : as in :func:`musen_pp_forces`.

    Returns
    -------
    MusenContactResult
        ``force``/``moment_1`` on the sphere; the wall gets ``-force``.
    """
    x = np.asarray(x, dtype=float)
    k = len(x)
    r = _as_values(radius, k)
    mass = _as_values(mass, k)
    w = _as_rows(omega, k)
    n = _as_rows(wall_normal, k)
    u_old = _as_rows(tang_overlap, k)

    rc = x - _as_rows(contact_point, k)
    rc_len = _length(rc)
    rc_norm = rc / rc_len[:, None]
    delta = r - rc_len
    if np.any(delta < 0):
        raise ValueError("musen_pw_forces needs touching spheres (r - |x - contact_point| >= 0)")

    rel_vel = (_as_rows(v, k) - _as_rows(wall_velocity, k)) + 0.0 + _cross(rc_norm, w) * r[:, None]
    vn = _dot(n, rel_vel)
    vt = rel_vel - vn[:, None] * n

    a = np.sqrt(r * delta)
    kn = 2 * props.youngs_modulus * a
    fc = 2. / 3. * delta * kn * np.abs(_dot(rc_norm, n))
    fd = TWO_SQRT_5_6 * props.alpha * vn * np.sqrt(kn * mass)
    normal_force = n * (fc + fd)[:, None]

    if increment:
        u_trial = _rotate_overlap(u_old, n) + vt * dt
    else:
        u_trial = u_old.copy()
    kt = 8 * props.shear_modulus * a
    shear = u_trial * (-kt)[:, None]
    damping = vt * (TWO_SQRT_5_6 * props.alpha * np.sqrt(kt * mass))[:, None]

    shear_len = _length(shear)
    friction = props.sliding_friction * np.abs(fc + fd)
    sliding = shear_len > friction
    capped = shear * friction[:, None] / np.where(sliding, shear_len, 1.0)[:, None]
    tang_force = np.where(sliding[:, None], capped, shear + damping)
    u_new = np.where(sliding[:, None], capped / np.where(kt != 0, -kt, 1.0)[:, None], u_trial)
    if not increment:
        u_new = u_old.copy()
    tang_damping = np.where(sliding[:, None], 0.0, damping)

    roll, w_len = _rolling(w, fc, r, props.rolling_friction)

    force = normal_force + tang_force
    moment = _cross(n, tang_force) * (-r)[:, None] + roll

    elastic = 0.4 * np.abs(fc) * delta + 0.5 * kt * _dot(u_new, u_new)
    if increment:
        normal_loss = -fd * vn * dt
        tangential_loss = -_dot(tang_damping, vt) * dt
        slip = u_trial - u_new
        sliding_loss = np.where(sliding, np.sqrt(_dot(tang_force, tang_force)) * np.sqrt(_dot(slip, slip)), 0.0)
        rolling_loss = props.rolling_friction * np.abs(fc) * r * w_len * dt
    else:
        normal_loss = tangential_loss = sliding_loss = rolling_loss = np.zeros(k)
    zeros = np.zeros((k, 3))
    return MusenContactResult(
        force=force, moment_1=moment, moment_2=zeros, tang_overlap=u_new, tang_overlap_trial=u_trial,
        tang_force=tang_force, tang_damping_force=tang_damping, normal_vector=n.copy(), overlap=delta,
        normal_elastic=fc, normal_damping=fd, normal_velocity=vn, tang_velocity=vt, kn=kn, kt=kt, sliding=sliding,
        rolling_torque_1=roll, rolling_torque_2=zeros.copy(), elastic_energy=elastic,
        normal_damping_loss=normal_loss, tangential_damping_loss=tangential_loss, sliding_loss=sliding_loss,
        rolling_loss=rolling_loss)
