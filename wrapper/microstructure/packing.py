"""Force-biased packing of spheres with fixed radii inside a spherical container.

The algorithm is the force-biased one of Moscinski, Bargiel et al. (1989) in the form of
Bezrukov, Bargiel and Stoyan (2002), as implemented in packing-generation (``-fba``),
adapted to what the paper needs:

* the container is a sphere, not a periodic box; its wall acts like a neighbour of
  infinite size (a sphere overlapping it is pushed inwards by its full overlap);
* for the core of an agglomerate the container may confine only the centres (the core
  boundary is an interface; see ``PackingSettings.core_containment``);
* the radii are fixed (two sizes) and the target density is the one the spheres already
  have, so the algorithm stops as soon as no pair overlaps and every sphere lies inside
  the container at the true radii, instead of at the densest jammed state.

Each sphere has its true radius ``r_i``. Two scale factors describe the state:

* the *outer* ratio ``s_out``: radii ``s_out r_i`` give the nominal density; it starts at
  ``initial_excess**(1/3)`` (nominal density above the target) and contracts each
  iteration by ``0.5**j * s_out0 * tau`` with ``j = ceil(-log10(phi_nominal - phi_inner))``,
  never below ``1 + final_excess``;
* the *inner* ratio ``s_in``: the largest scale at which nothing overlaps,
  ``min(min_ij |x_i - x_j| / (r_i + r_j), min_i (R - |x_i|) / r_i)``.

Pairs overlapping at the outer scale push each other apart with the "force"
``F_ij = d_i d_j (1 - r_ij^2 / D_ij^2)``, ``D_ij = s_out (d_i + d_j) / 2``, and sphere i moves
by ``eps / (2 d_i) * s_out^2 * sum_j F_ij u_ij`` (``u_ij`` the unit vector from j to i). For two
equal spheres and ``eps = 0.5`` this moves each by half the overlap; a small sphere moves
further than a large one. The packing is finished when ``s_in >= 1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from wrapper.errors import PackingError
import wrapper.microstructure.portable as portable
from wrapper.microstructure.neighbours import SPLIT_RATIO, close_pairs
from wrapper.microstructure.parameters import PackingSettings


@dataclass(frozen=True)
class PackingResult:
    """Outcome of one packing stage.

    ``positions`` [m] are the packed centres; ``iterations`` the force-biased iterations
    used; ``inner_ratio`` the final ``s_in`` (>= 1: no overlap, all spheres inside).
    """

    positions: np.ndarray
    iterations: int
    inner_ratio: float
    neighbour_rebuilds: int


class _NeighbourList:
    """Verlet list of candidate pairs: every pair closer than ``s (r_i + r_j) + skin``.

    Rebuilt only when some sphere has moved more than half the skin since the last build,
    which keeps the per-iteration cost at a few vectorised passes over the pairs.
    """

    def __init__(self, radii: np.ndarray, skin: float) -> None:
        self.radii = radii
        self.skin = skin
        self.rebuilds = 0
        self.i = np.empty(0, dtype=np.intp)
        self.j = np.empty(0, dtype=np.intp)
        self._reference: np.ndarray | None = None

    def update(self, x: np.ndarray, scale: float) -> None:
        if self._reference is not None:
            moved = np.einsum("ij,ij->i", x - self._reference, x - self._reference)
            if moved.max(initial=0.0) <= (0.5 * self.skin) ** 2:
                return
        self.i, self.j = close_pairs(x, self.radii, scale, self.skin)
        self._reference = x.copy()
        self.rebuilds += 1


def inner_ratio(positions: np.ndarray, radii: np.ndarray, container_radius: float) -> float:
    """Largest scale of the radii at which no pair overlaps and all spheres lie inside."""
    if len(radii) == 0:
        return math.inf
    wall = float(np.min((container_radius - np.linalg.norm(positions, axis=1)) / radii))
    if len(radii) < 2:
        return wall
    if radii.max() <= SPLIT_RATIO * radii.min():
        pairs = cKDTree(positions).query_pairs(2.0 * radii.max(), output_type="ndarray")
        i, j = pairs[:, 0], pairs[:, 1]
    else:  # wide distributions: the pairs that can set the minimum (ratio < 1.5)
        i, j = close_pairs(positions, radii, 1.5, 0.0)
    if len(i) == 0:
        return wall
    ratio = np.linalg.norm(positions[j] - positions[i], axis=1) / (radii[i] + radii[j])
    return min(wall, float(ratio.min()))


def _pair_moves(x: np.ndarray, d: np.ndarray, i: np.ndarray, j: np.ndarray, dx: np.ndarray, dist2: np.ndarray,
                reach: np.ndarray, strength: float) -> np.ndarray:
    """The moves (n, 3) [m] of the pair pushes at the outer scale: every pair (i, j) closer
    than ``reach`` (the outer diameters' sum) pushes both apart along their centre line
    with ``d_i d_j (1 - |dx|^2 / reach^2)``, scaled by ``strength / 2`` and shared in the
    inverse ratio of their diameters ``d``."""
    D2 = reach**2
    hit = dist2 < D2
    ih, jh = i[hit], j[hit]
    dist = np.sqrt(dist2[hit])
    # Coincident centres get an arbitrary but deterministic direction.
    safe = np.where(dist > 0.0, dist, 1.0)
    u = dx[hit] / safe[:, None]
    u[dist == 0.0] = (1.0, 0.0, 0.0)
    force = d[ih] * d[jh] * (1.0 - dist2[hit] / D2[hit])
    push = (0.5 * strength) * force[:, None] * u
    move = np.empty_like(x)
    idx = np.concatenate([ih, jh])
    inv_d = np.concatenate([1.0 / d[ih], -1.0 / d[jh]])
    for k in range(3):
        w = np.concatenate([push[:, k], push[:, k]]) * inv_d
        move[:, k] = np.bincount(idx, weights=w, minlength=len(x))
    return move


def _add_wall_moves(move: np.ndarray, x: np.ndarray, norm: np.ndarray, over: np.ndarray, eps: float) -> None:
    """The container wall's push, added to ``move``: a neighbour of infinite size takes
    none of the overlap, so a sphere reaching ``over`` [m] beyond it moves back by 2 eps over."""
    out = over > 0.0
    if np.any(out):
        safe_norm = np.where(norm[out] > 0.0, norm[out], 1.0)
        move[out] -= (2.0 * eps * over[out] / safe_norm)[:, None] * x[out]


def force_biased_packing(
    positions: np.ndarray,
    radii: np.ndarray,
    container_radius: float,
    settings: PackingSettings = PackingSettings(),
    *,
    containment: str = "sphere",
) -> PackingResult:
    """Move spheres of fixed radii until none overlaps and all lie inside the container.

    Parameters
    ----------
    positions : (n, 3) array of initial centres [m], overlaps allowed.
    radii : (n,) array of radii [m]; they are not changed.
    container_radius : radius R [m] of the spherical container centred at the origin.
    settings : controls of the algorithm.
    containment : ``"sphere"``: every sphere lies inside, ``|x_i| + r_i <= R``;
        ``"centre"``: every centre lies inside, ``|x_i| <= R`` (the container is then an
        interface, not a wall, as for the core of an agglomerate).

    Returns
    -------
    PackingResult
        Packed positions with ``|x_i - x_j| >= r_i + r_j`` and the containment condition.

    Raises
    ------
    PackingError
        When ``settings.max_iterations`` iterations do not remove all overlaps, which
        happens when the spheres are too dense to be packed.
    """
    x = np.array(positions, dtype=float, copy=True)
    r = np.asarray(radii, dtype=float)
    n = len(r)
    if n == 0:
        return PackingResult(x.reshape(0, 3), 0, math.inf, 0)
    R = float(container_radius)
    if containment not in ("sphere", "centre"):
        raise ValueError(f"containment must be 'sphere' or 'centre', got {containment!r}")
    # At the outer scale a sphere reaches s_out r from its centre; for centre containment
    # only the excess (s_out - 1) r must fit, which leaves every centre strictly inside.
    centre_only = containment == "centre"
    if containment == "sphere" and r.max() > R:
        raise PackingError(f"a sphere of radius {r.max():g} m does not fit a container of {R:g} m")
    volume_fraction = float(np.sum(portable.cube(r))) / R**3  # not r**3: CPU-independent bits
    d = 2.0 * r
    eps = settings.step
    s0 = settings.initial_excess ** (1.0 / 3.0)
    s_floor = 1.0 + settings.final_excess
    s_out = max(s0, s_floor)
    shrink = s0 * settings.contraction_rate
    neighbours = _NeighbourList(r, skin=0.5 * r.min())

    for iteration in range(settings.max_iterations + 1):
        neighbours.update(x, s_out)
        i, j = neighbours.i, neighbours.j
        dx = x[i] - x[j]  # from j to i
        dist2 = np.einsum("ij,ij->i", dx, dx)
        sum_r = r[i] + r[j]
        norm = np.sqrt(np.einsum("ij,ij->i", x, x))
        s_wall = float(np.min((R - norm) / r)) if containment == "sphere" else (
            math.inf if norm.max() <= R else -math.inf
        )
        s_pair = float(np.sqrt(np.min(dist2 / sum_r**2))) if len(i) else math.inf
        s_in = min(s_wall, s_pair)
        if s_in >= 1.0:
            return PackingResult(x, iteration, s_in, neighbours.rebuilds)
        if iteration == settings.max_iterations:
            break

        move = _pair_moves(x, d, i, j, dx, dist2, s_out * sum_r, eps * s_out**2)
        _add_wall_moves(move, x, norm, norm + (s_out - centre_only) * r - R, eps)
        x += move

        # Contract the outer ratio (never below the floor just above the true radii).
        gap = volume_fraction * (s_out**3 - max(s_in, 0.0) ** 3)
        if gap > 0.0:
            j_exp = math.ceil(-math.log10(gap))
            s_out = max(s_floor, s_out - 0.5 ** max(j_exp, 0) * shrink)

    raise PackingError(
        f"force-biased packing did not remove all overlaps in {settings.max_iterations} "
        f"iterations (inner ratio {s_in:.6f} < 1): density {volume_fraction:.4f} cannot be "
        "packed in this container"
    )
