"""Paired comparisons: the same agglomerate in the same direction under two settings.

Pairing removes the agglomerate-to-agglomerate and direction-to-direction variation, which
is most of the scatter of the breakage characteristics; what is left is the run-to-run
scatter of the setting itself.
"""

from __future__ import annotations

import numpy as np


def paired_ratio(reference: np.ndarray, other: np.ndarray) -> dict[str, float]:
    """Ratio of the means of paired samples, ``sum(other) / sum(reference)``.

    Returns ``ratio``, its standard error ``se`` (delta method: the standard deviation of
    ``other - ratio * reference`` over ``sqrt(n) * mean(reference)``; NaN for one pair),
    ``median`` of the pair ratios (robust to single outlying pairs) and ``max_dev``, the
    largest ``|other/reference - 1|``, and ``n``.
    """
    a, b = np.asarray(reference, dtype=float), np.asarray(other, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or len(a) == 0:
        raise ValueError("paired_ratio needs two 1-d arrays of the same, non-zero length")
    r = float(b.sum() / a.sum())
    se = float(np.std(b - r * a, ddof=1) / (np.sqrt(len(a)) * a.mean())) if len(a) > 1 else float("nan")
    return {"ratio": r, "se": se, "median": float(np.median(b / a)), "max_dev": float(np.max(np.abs(b / a - 1.0))),
            "n": len(a)}


def tolerance_verdict(ratio: float, se: float, tolerance: float = 0.05, z: float = 2.0) -> str:
    """Whether a ratio is shown to lie within ``1 +- tolerance``.

    ``"within"`` when the whole interval ``ratio +- z se`` lies inside ``[1 - tolerance,
    1 + tolerance]``, ``"outside"`` when it lies wholly outside that band, ``"undecided"``
    otherwise (too few pairs for the scatter), and ``"undecided"`` for a NaN standard
    error (one pair). With ``z = 2`` the statement holds at about 95 % confidence.
    """
    if not (tolerance > 0 and z > 0):
        raise ValueError("tolerance and z must be positive")
    if not np.isfinite(ratio) or not np.isfinite(se):
        return "undecided"
    lo, hi = ratio - z * se, ratio + z * se
    if lo >= 1.0 - tolerance and hi <= 1.0 + tolerance:
        return "within"
    if hi < 1.0 - tolerance or lo > 1.0 + tolerance:
        return "outside"
    return "undecided"
