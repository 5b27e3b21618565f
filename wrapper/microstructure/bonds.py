"""The bond network of the paper's Section 2.2.

For a threshold ``l`` the graph ``G(l)`` has a bond between every pair of spheres whose
surface distance ``g_ij = |x_i - x_j| - r_i - r_j`` is at most ``l``, plus the bonds needed
to make it connected with minimal total length. Adding those edges with Kruskal's
algorithm to the threshold graph picks exactly the edges of the minimum spanning tree
(MST, weights ``g_ij``) that are longer than ``l``, so ``G(l) = {g_ij <= l} ∪ MST``.

Every bond is a cylinder of radius ``R_B = r_B min(r_i, r_j)`` on the line between the two
centres. Its binder volume is the part of that cylinder outside both spheres::

    V = pi R_B^2 L - sum_{k=i,j} [ pi R_B^2 z_k + pi h_k^2 (3 r_k - h_k) / 3 ],
    z_k = sqrt(r_k^2 - R_B^2),   h_k = r_k - z_k,

where ``L`` is the centre distance: from the full cylinder between the centres we remove,
for each sphere, the straight part ``0 <= s <= z_k`` (where the disc of radius R_B lies
inside the sphere) and the spherical cap of height ``h_k`` beyond it. This is exact for
non-overlapping spheres. ``pi R_B^2`` times MUSEN's free length ``L - z_i - z_j`` also
counts the two caps, which lie inside the spheres (``binder_volume="free_length"``).

The volume ``V(l)`` is a step function of ``l``: it jumps at each ``g_ij`` of a pair that is
not an MST edge. The optimal threshold ``l*`` is found exactly by evaluating every step and
choosing the one with total volume closest to ``b`` times the particle volume.

The paper leaves three of these choices open; :class:`NetworkSettings` offers the other
readings (docs/microstructure.md compares the networks they give): the bond volume as
``pi R_B^2`` times the free length between the cap planes or times the surface gap, the
spanning tree on centre distance, and l* as the largest threshold whose volume does not
exceed the target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, minimum_spanning_tree
from scipy.spatial import cKDTree

import wrapper.microstructure.portable as portable
from wrapper.microstructure.neighbours import close_pairs
from wrapper.microstructure.parameters import NetworkSettings


@dataclass(frozen=True)
class BondNetwork:
    """Bonds as plain arrays, OpenPNM style.

    Attributes
    ----------
    pairs : (m, 2) int array of sphere indices, ``i < j``, sorted.
    radii : (m,) bond radii [m].
    lengths : (m,) centre distances [m].
    volumes : (m,) binder volume of each bond [m^3].
    threshold : the optimal surface-distance threshold ``l*`` [m]; ``None`` when the
        spanning tree alone is closest to the target volume.
    target_volume : ``b`` times the particle volume [m^3].
    n_tree_only : number of bonds that are MST edges longer than the threshold.
    """

    pairs: np.ndarray
    radii: np.ndarray
    lengths: np.ndarray
    volumes: np.ndarray
    threshold: float | None
    target_volume: float
    n_tree_only: int

    @property
    def binder_volume(self) -> float:
        """Total binder volume [m^3]."""
        return float(self.volumes.sum())


def bond_volume(
    length: np.ndarray, r_i: np.ndarray, r_j: np.ndarray, bond_radius: np.ndarray, definition: str = "exact"
) -> np.ndarray:
    """Binder volume [m^3] of cylindrical bonds between non-overlapping spheres.

    ``definition``: ``"exact"`` (the formula of the module docstring), ``"free_length"``
    (``pi R_B^2 (L - z_i - z_j)``) or ``"gap"`` (``pi R_B^2 (L - r_i - r_j)``); see
    :class:`NetworkSettings`. All arguments in metres.
    """
    area = math.pi * bond_radius**2
    if definition == "gap":
        return area * (length - r_i - r_j)
    inside = np.zeros_like(np.asarray(length, dtype=float))
    for r in (r_i, r_j):
        z = np.sqrt(r**2 - bond_radius**2)
        if definition == "free_length":
            inside = inside + area * z
            continue
        h = r - z
        inside = inside + area * z + math.pi * h**2 * (3.0 * r - h) / 3.0
    return area * length - inside


def _candidate_pairs(positions: np.ndarray, radii: np.ndarray, max_gap: float, by_centre: bool = False):
    """The pairs with surface gap < max_gap (``by_centre``: every pair with centre distance
    <= 2 max(r) + max_gap, a superset, as a tree on centre distance needs): indices,
    centre distances and gaps."""
    if by_centre:
        pairs = cKDTree(positions).query_pairs(2.0 * radii.max() + max_gap, output_type="ndarray")
        i, j = pairs[:, 0], pairs[:, 1]
    else:
        i, j = close_pairs(positions, radii, 1.0, max_gap)
    length = np.linalg.norm(positions[j] - positions[i], axis=1)
    return i, j, length, length - radii[i] - radii[j]


def _candidates(positions: np.ndarray, radii: np.ndarray, target: float, bond_radius_ratio: float,
                settings: NetworkSettings) -> tuple[np.ndarray, ...]:
    """The candidate pairs (i, j, centre distance, surface gap, bond radius, bond volume,
    ``known``: within the range in which every pair is known), in a stable order by gap.

    Candidates reach up to a surface gap large enough that the candidate graph is
    connected (then its MST is the MST of the complete graph: every MST edge is no longer
    than the bottleneck) and its total volume reaches the target (then the optimal
    threshold lies inside the candidates). For a tree on centre distance the candidates are
    all pairs up to a centre distance, for the same reason; the threshold steps still use
    only the pairs up to max_gap, the range in which every pair is known."""
    n = len(radii)
    by_centre = settings.connectivity == "centre"
    max_gap = float(radii.min())
    while True:
        i, j, length, gap = _candidate_pairs(positions, radii, max_gap, by_centre)
        known = gap <= max_gap
        if not by_centre:
            i, j, length, gap, known = i[known], j[known], length[known], gap[known], known[known]
        if settings.bond_radius == "mean":
            rb = bond_radius_ratio * 0.5 * (radii[i] + radii[j])
        else:
            rb = bond_radius_ratio * np.minimum(radii[i], radii[j])
        volume = bond_volume(length, radii[i], radii[j], rb, settings.binder_volume)
        graph = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
        n_components, _ = connected_components(graph, directed=False)
        if n_components == 1 and volume[known].sum() >= target:
            break
        max_gap *= 2.0

    # Stable order by gap, so equal gaps are handled identically on every run.
    order = np.lexsort((j, i, gap))
    return tuple(a[order] for a in (i, j, length, gap, rb, volume, known))


def _in_spanning_tree(i: np.ndarray, j: np.ndarray, metric: np.ndarray, n: int, shift: float) -> np.ndarray:
    """Which pairs (i, j) of n spheres form the minimum spanning tree on ``metric`` (the
    surface or the centre distance). A constant shift keeps weights positive (scipy treats
    zero as "no edge") and does not change which spanning tree is minimal."""
    weight = metric - metric.min() + shift
    tree = minimum_spanning_tree(coo_matrix((weight, (i, j)), shape=(n, n)).tocsr()).tocoo()
    key = i.astype(np.int64) * n + j
    key_order = np.argsort(key)
    tree_key = np.minimum(tree.row, tree.col).astype(np.int64) * n + np.maximum(tree.row, tree.col)
    in_tree = np.zeros(len(i), dtype=bool)
    in_tree[key_order[np.searchsorted(key, tree_key, sorter=key_order)]] = True
    return in_tree


def bond_network(
    positions: np.ndarray,
    radii: np.ndarray,
    binder: float,
    bond_radius_ratio: float,
    settings: NetworkSettings = NetworkSettings(),
) -> BondNetwork:
    """Connected bond network whose binder volume is closest to ``binder`` x particle volume.

    Parameters
    ----------
    positions : (n, 3) sphere centres [m] of a non-overlapping packing.
    radii : (n,) sphere radii [m].
    binder : relative binder volume b [-].
    bond_radius_ratio : r_B [-]; bond radius = r_B x the smaller radius of the pair (or
        their mean, ``settings.bond_radius = "mean"``).
    settings : the readings of the choices the paper leaves open (bond volume, spanning
        tree weights, rule for l*); the defaults are those of the module docstring.
    """
    n = len(radii)
    # portable.cube(), not radii**3: the target, and so l*, the same on every CPU (portable.py).
    target = binder * float(np.sum(4.0 / 3.0 * math.pi * portable.cube(radii)))
    empty = np.empty(0)
    if n < 2:
        return BondNetwork(np.empty((0, 2), dtype=np.int64), empty, empty, empty, None, target, 0)
    by_centre = settings.connectivity == "centre"
    i, j, length, gap, rb, volume, known = _candidates(positions, radii, target, bond_radius_ratio, settings)
    in_tree = _in_spanning_tree(i, j, length if by_centre else gap, n, float(radii.min()))

    # V(l): tree volume plus the non-tree pairs with gap <= l, in gap order. A step is
    # only a valid threshold at the last of a run of equal gaps.
    rest = np.flatnonzero(~in_tree & known)
    steps = np.concatenate([[0.0], np.cumsum(volume[rest])])
    totals = volume[in_tree].sum() + steps
    valid = np.ones(len(totals), dtype=bool)
    rest_gap = gap[rest]
    valid[1:-1] = rest_gap[:-1] < rest_gap[1:]
    candidates = np.flatnonzero(valid)
    if settings.threshold == "at_most":
        below = candidates[totals[candidates] <= target]
        best = int(below[-1]) if len(below) else 0
    else:
        best = int(candidates[np.argmin(np.abs(totals[candidates] - target))])
    threshold = float(rest_gap[best - 1]) if best > 0 else None

    chosen = in_tree.copy()
    chosen[rest[:best]] = True
    n_tree_only = int(np.sum(in_tree & (gap > (threshold if threshold is not None else -math.inf))))

    pairs = np.stack([i[chosen], j[chosen]], axis=1).astype(np.int64)
    sort = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return BondNetwork(
        pairs=pairs[sort],
        radii=rb[chosen][sort],
        lengths=length[chosen][sort],
        volumes=volume[chosen][sort],
        threshold=threshold,
        target_volume=target,
        n_tree_only=n_tree_only,
    )
