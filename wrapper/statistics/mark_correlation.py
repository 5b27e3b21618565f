"""The mark correlation function of compression directions and breakage energies.

The paper (Section 4.2) estimates, for the marked point pattern {(S_i, L_i)} of directions
S_i on the unit sphere and breakage energies L_i, the correlation coefficient of the mark
pairs (L_i, L_j) whose directions lie at angular distance r, with an Epanechnikov kernel
``k(t) = 3/(4h) (1 - t^2/h^2)`` for ``|t| <= h``, ``k_ij(r) = k(d(S_i, S_j) - r)``:

    theta(r) = [ sum k L_i L_j / sum k - (sum k L_i / sum k)^2 ]
               / | sum k L_i^2 / sum k - (sum k L_i / sum k)^2 |

The sums run over ordered pairs (i, j), i != j (a point is not its own neighbour: with
i = j the value at r = 0 would be 1 by construction). With ``reflect=True`` (the paper's
choice) every direction is also present as -S_i with the same mark. Where no pair lies
within h of r the estimate is NaN.

Default bandwidth: the typical spacing of the points, ``h = sqrt(4 pi / N)`` with N the
number of points after reflection (the side of the area each point has on the unit
sphere; 0.25 rad for the paper's 100 directions). The rule of thumb of Stoyan and Stoyan
that spatstat uses for Epanechnikov kernels in the plane, ``0.15 / sqrt(lambda)`` with
``lambda = N / (4 pi)``, gives 0.038 rad there: far below the nearest-neighbour distance
of evenly spread directions (about 0.25 rad), so every r below it would have no pair in
its window. Pass ``bandwidth`` for another choice.
"""

from __future__ import annotations

import math

import numpy as np

from wrapper.errors import ParameterError
from wrapper.statistics.directions import angular_distance, check_unit_vectors, reflect


def default_bandwidth(n_points: int) -> float:
    """Epanechnikov half-width [rad]: the point spacing sqrt(4 pi / n_points)."""
    return math.sqrt(4.0 * math.pi / n_points)


def epanechnikov(t: np.ndarray, h: float) -> np.ndarray:
    return np.where(np.abs(t) <= h, 0.75 / h * (1.0 - (t / h) ** 2), 0.0)


def mark_correlation(
    directions: np.ndarray,
    marks: np.ndarray,
    r: np.ndarray,
    bandwidth: float | None = None,
    *,
    reflect_points: bool = True,
) -> np.ndarray:
    """The kernel estimate theta(r) of the paper at the angular distances ``r`` [rad].

    Parameters
    ----------
    directions : (n, 3) unit vectors (compression directions).
    marks : (n,) marks (breakage energies [J]; any unit, the estimate is scale-free).
    r : angular distances [rad] at which to estimate, in [0, pi].
    bandwidth : kernel half-width h [rad]; default :func:`default_bandwidth` of the
        number of points used.
    reflect_points : add -S_i with mark L_i for every point (the paper does).
    """
    points = check_unit_vectors(directions)
    marks = np.asarray(marks, dtype=float)
    if marks.shape != (len(points),) or not np.all(np.isfinite(marks)):
        raise ParameterError("marks must be one finite number per direction")
    if reflect_points:
        points, marks = reflect(points, marks)
    r = np.atleast_1d(np.asarray(r, dtype=float))
    h = default_bandwidth(len(points)) if bandwidth is None else float(bandwidth)
    if not h > 0:
        raise ParameterError("bandwidth must be > 0")

    # Unordered pairs i < j; each stands for the ordered pairs (i, j) and (j, i).
    i, j = np.triu_indices(len(points), 1)
    d = angular_distance(points[i], points[j])
    li, lj = marks[i], marks[j]
    # Only pairs within h of some r contribute: sort by distance and slice per r.
    order = np.argsort(d)
    d, li, lj = d[order], li[order], lj[order]
    prod, lsum, sqsum = li * lj, li + lj, li * li + lj * lj
    lo = np.searchsorted(d, r - h, side="left")
    hi = np.searchsorted(d, r + h, side="right")
    theta = np.full(len(r), np.nan)
    for k in range(len(r)):
        a, b = lo[k], hi[k]
        if a == b:
            continue
        w = epanechnikov(d[a:b] - r[k], h)
        total = 2.0 * w.sum()  # ordered pairs
        if total <= 0:
            continue
        mean = (w @ lsum[a:b]) / total
        num = 2.0 * (w @ prod[a:b]) / total - mean * mean
        den = abs((w @ sqsum[a:b]) / total - mean * mean)
        theta[k] = num / den if den > 0 else np.nan
    return theta


def mark_permutation_test(
    directions: np.ndarray,
    marks: np.ndarray,
    r: np.ndarray,
    rng: np.random.Generator,
    *,
    bandwidth: float | None = None,
    small_angle: float | None = None,
    n_permutations: int = 999,
) -> dict[str, object]:
    """Is theta(r) at small angles larger than with marks shuffled among the directions?

    Under the null hypothesis (the energy does not depend on the direction) every
    permutation of the marks is as likely as the observed one. The statistic is the mean of
    theta over the r <= ``small_angle`` (default: twice the bandwidth); the p-value is
    (1 + #permutations with a statistic >= the observed) / (1 + n_permutations). Also
    returns the pointwise 2.5 % and 97.5 % envelopes of theta under the null.

    ``rng`` is the only source of randomness (record its seed with the result).
    """
    points = check_unit_vectors(directions)
    marks = np.asarray(marks, dtype=float)
    r = np.atleast_1d(np.asarray(r, dtype=float))
    h = default_bandwidth(2 * len(points)) if bandwidth is None else float(bandwidth)
    limit = 2.0 * h if small_angle is None else float(small_angle)
    small = r <= limit
    if not small.any():
        raise ParameterError("no r at or below the small angle")
    observed = mark_correlation(points, marks, r, h)
    null = np.empty((n_permutations, len(r)))
    for k in range(n_permutations):
        null[k] = mark_correlation(points, rng.permutation(marks), r, h)
    stat = float(np.nanmean(observed[small]))
    null_stat = np.nanmean(null[:, small], axis=1)
    p = (1.0 + float(np.sum(null_stat >= stat))) / (1.0 + n_permutations)
    return {"theta": observed, "envelope_low": np.nanpercentile(null, 2.5, axis=0),
            "envelope_high": np.nanpercentile(null, 97.5, axis=0), "statistic": stat,
            "p_value": p, "bandwidth": h, "small_angle": limit}
