"""Paired comparisons: the same agglomerate in the same direction under two settings.

Pairing removes the agglomerate-to-agglomerate and direction-to-direction variation, which
is most of the scatter of the breakage characteristics; what is left is the run-to-run
scatter of the setting itself.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import t as student_t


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


def paired_interval(ratio: float, se: float, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided interval ``ratio -+ t se`` for a paired ratio of ``n`` pairs, with Student's
    ``t`` quantile for ``n - 1`` degrees of freedom (2.57 for 6 pairs, 2.07 for 24; with 2
    pairs the standard error itself is a guess, and t = 12.7 says so). NaN for one pair."""
    if not 0.0 < confidence < 1.0:
        raise ValueError("confidence must lie between 0 and 1")
    if n < 2 or not np.isfinite(se):
        return float("nan"), float("nan")
    t = float(student_t.ppf(0.5 + confidence / 2.0, n - 1))
    return ratio - t * se, ratio + t * se


def tolerance_verdict(ratio: float, se: float, n: int, tolerance: float = 0.05, confidence: float = 0.95) -> str:
    """Whether a paired ratio is shown to lie within ``1 +- tolerance``.

    ``"within"`` when its whole :func:`paired_interval` lies inside ``[1 - tolerance,
    1 + tolerance]``, ``"outside"`` when the interval lies wholly outside that band,
    ``"undecided"`` otherwise (too few pairs for the scatter) and for a single pair.
    """
    if not tolerance > 0:
        raise ValueError("tolerance must be positive")
    lo, hi = paired_interval(ratio, se, n, confidence)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "undecided"
    if lo >= 1.0 - tolerance and hi <= 1.0 + tolerance:
        return "within"
    if hi < 1.0 - tolerance or lo > 1.0 + tolerance:
        return "outside"
    return "undecided"
