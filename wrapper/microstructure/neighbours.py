"""Pairs of spheres closer than a multiple of their radii, for any size distribution.

``close_pairs(x, r, scale, extra)`` gives every pair with ``|x_i - x_j| < scale (r_i + r_j)
+ extra``. For narrow distributions (``r_max <= SPLIT_RATIO r_min``, the paper's two sizes)
one k-d tree query with the cutoff of the two largest spheres finds them, in the order the
packing has always used (so the paper's agglomerates keep their bytes). For wide ones
that query would pair every small sphere with all spheres within ``2 r_max`` (at 1:10,
a thousand neighbours each); the spheres are then split into size classes a factor 2
wide, and each pair of classes is queried with its own cutoff, so the work stays close
to N log N.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

import wrapper.microstructure.portable as portable

SPLIT_RATIO = 3.0
CLASS_FACTOR = 2.0


def close_pairs(x: np.ndarray, radii: np.ndarray, scale: float, extra: float) -> tuple[np.ndarray, np.ndarray]:
    """(i, j), ``i < j``, of the pairs with ``|x_i - x_j| < scale (r_i + r_j) + extra`` [m]."""
    n = len(radii)
    if n < 2:
        return np.empty(0, dtype=np.intp), np.empty(0, dtype=np.intp)
    r_min, r_max = float(radii.min()), float(radii.max())
    if r_max <= SPLIT_RATIO * r_min:
        pairs = cKDTree(x).query_pairs(scale * 2.0 * r_max + extra, output_type="ndarray")
        i, j = pairs[:, 0], pairs[:, 1]
    else:
        # The C library's log (math, portable.log), not np.log, whose kernel rounds by the
        # CPU's SIMD extensions: a class boundary, and so the order of the pairs (and the
        # packing's sums over them), must not move from one CPU to another.
        n_classes = int(math.floor(math.log(r_max / r_min) / math.log(CLASS_FACTOR))) + 1
        label = np.minimum((portable.log(radii / r_min) / math.log(CLASS_FACTOR)).astype(int), n_classes - 1)
        members = [np.flatnonzero(label == c) for c in range(n_classes)]
        top = [float(radii[m].max()) if len(m) else 0.0 for m in members]
        trees = [cKDTree(x[m]) if len(m) else None for m in members]
        chunks_i, chunks_j = [], []
        for a in range(n_classes):
            if trees[a] is None:
                continue
            for b in range(a, n_classes):
                if trees[b] is None:
                    continue
                cut = scale * (top[a] + top[b]) + extra
                if a == b:
                    p = trees[a].query_pairs(cut, output_type="ndarray")
                    ia, jb = members[a][p[:, 0]], members[a][p[:, 1]]
                else:
                    m = trees[a].sparse_distance_matrix(trees[b], cut, output_type="ndarray")
                    ia, jb = members[a][m["i"]], members[b][m["j"]]
                chunks_i.append(np.minimum(ia, jb))
                chunks_j.append(np.maximum(ia, jb))
        i = np.concatenate(chunks_i) if chunks_i else np.empty(0, dtype=np.intp)
        j = np.concatenate(chunks_j) if chunks_j else np.empty(0, dtype=np.intp)
    d = x[j] - x[i]
    keep = np.einsum("ij,ij->i", d, d) < (scale * (radii[i] + radii[j]) + extra) ** 2
    return i[keep], j[keep]
