"""Fragments of a bonded agglomerate and the paper's breakage criterion (Section 4.1).

Fragments are the connected components of the intact bond network. Debris, fragments of
fewer than ``min_particles`` (4) spheres, is left out of the count. The agglomerate is
*broken* when at least two non-debris fragments exist and the largest holds at most
``max_largest_fraction`` (90 %) of the agglomerate's volume. The denominator is the total
volume of all spheres of the agglomerate (debris included), since that is what the
agglomerate's volume is before it breaks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

MIN_FRAGMENT_PARTICLES = 4
MAX_LARGEST_FRACTION = 0.9

# The volume share of the largest fragment is a ratio of float sums, whose rounding
# (summed in a different order by each code path) can put a share of exactly 90 % a few
# ulps above 0.9. The paper's "at most 90 %" must hold it; no real share lies this close
# to the limit without being on it (one small sphere is ~1e-4 of an agglomerate).
FRACTION_TOLERANCE = 1e-9


def largest_within(fraction, max_largest_fraction: float = MAX_LARGEST_FRACTION):
    """Whether the largest fragment's volume share is at most ``max_largest_fraction``
    (float or array), up to the rounding of the volume sums."""
    return fraction <= max_largest_fraction + FRACTION_TOLERANCE


@dataclass(frozen=True)
class FragmentState:
    """Fragments at one moment: count (without debris), largest volume fraction, broken."""

    n_fragments: int
    largest_fraction: float
    broken: bool


def fragment_labels(n: int, pairs: np.ndarray) -> np.ndarray:
    """Component label of each of the ``n`` spheres for the bonds ``pairs`` (k, 2)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def fragment_state(
    labels: np.ndarray,
    volumes: np.ndarray,
    *,
    min_particles: int = MIN_FRAGMENT_PARTICLES,
    max_largest_fraction: float = MAX_LARGEST_FRACTION,
) -> FragmentState:
    """Apply the breakage criterion to a labelling of the spheres (volumes in m^3)."""
    counts = np.bincount(labels)
    fragment_volume = np.bincount(labels, weights=volumes)
    keep = counts >= min_particles
    n_fragments = int(np.sum(keep))
    largest = float(fragment_volume[keep].max()) if n_fragments else 0.0
    fraction = largest / float(np.sum(volumes))
    return FragmentState(
        n_fragments=n_fragments,
        largest_fraction=fraction,
        broken=n_fragments >= 2 and bool(largest_within(fraction, max_largest_fraction)),
    )
