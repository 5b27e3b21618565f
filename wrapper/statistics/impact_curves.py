"""Breakage probability against the mass-specific impact energy: Vogel and Peukert's curve.

Vogel and Peukert (Powder Technology 2003) describe the breakage probability of particles
of size x after k impacts at the mass-specific impact energy W_m [J/kg] by

    S = 1 - exp(-f_Mat x k (W_m - W_m,min))   for W_m > W_m,min, else 0,

with the material parameter f_Mat [kg/(J m)] and the threshold W_m,min [J/kg]. Here each
run is one impact (k = 1) of an agglomerate of diameter x = 2 r, and its outcome is the
paper's breakage decision at the end; the two parameters are fitted by maximum likelihood
over the runs' Bernoulli outcomes, with percentile bootstrap intervals (runs resampled
within each impact energy). SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

EPS = 1e-12


def vogel_peukert(w_m: np.ndarray, f_mat: float, w_min: float, size: float, impacts: int = 1) -> np.ndarray:
    """Breakage probability at the mass-specific energies ``w_m`` [J/kg]."""
    w = np.asarray(w_m, dtype=float)
    return np.where(w > w_min, 1.0 - np.exp(-f_mat * size * impacts * np.clip(w - w_min, 0.0, None)), 0.0)


@dataclass(frozen=True)
class MasterCurve:
    """A fitted curve: f_Mat [kg/(J m)], W_m,min [J/kg] with 95 % intervals."""

    f_mat: float
    w_min: float
    f_mat_interval: tuple[float, float]
    w_min_interval: tuple[float, float]
    size: float  # m
    impacts: int
    n_runs: int
    converged_resamples: int

    def probability(self, w_m: np.ndarray) -> np.ndarray:
        return vogel_peukert(w_m, self.f_mat, self.w_min, self.size, self.impacts)

    def to_dict(self) -> dict:
        return {"f_mat": self.f_mat, "w_min": self.w_min, "f_mat_interval": list(self.f_mat_interval),
                "w_min_interval": list(self.w_min_interval), "size": self.size, "impacts": self.impacts,
                "n_runs": self.n_runs, "converged_resamples": self.converged_resamples,
                "units": "f_mat kg/(J m), w_min J/kg, size m"}


def _negative_log_likelihood(params: np.ndarray, w: np.ndarray, broken: np.ndarray, size: float, impacts: int) -> float:
    log_f, w_min = params
    s = np.clip(vogel_peukert(w, math.exp(log_f), w_min, size, impacts), EPS, 1.0 - EPS)
    return -float(np.sum(np.where(broken, np.log(s), np.log1p(-s))))


def _fit(w: np.ndarray, broken: np.ndarray, size: float, impacts: int,
         start: tuple[float, float] | None = None) -> tuple[float, float] | None:
    if broken.all() or not broken.any():
        return None  # the two parameters are not both determined
    lowest_broken = float(w[broken].min())
    highest_intact = float(w[~broken].max())
    if start is not None:  # (a bootstrap resample: from the full fit)
        starts = [(math.log(start[0]), start[1])]
    else:
        starts = [(math.log(scale / (size * impacts * max(np.median(w) - w0, EPS))), w0)
                  for w0 in (0.0, 0.5 * lowest_broken, 0.9 * min(lowest_broken, highest_intact))
                  for scale in (0.5, 2.0, 8.0)]
    best = None
    for x0 in starts:
        res = minimize(_negative_log_likelihood, np.array(x0), args=(w, broken, size, impacts),
                       method="Nelder-Mead", options={"xatol": 1e-8, "fatol": 1e-10, "maxiter": 4000})
        if best is None or res.fun < best.fun:
            best = res
    w_min = float(min(max(best.x[1], 0.0), lowest_broken))
    return math.exp(best.x[0]), w_min


def why_not_fitted(w_m: np.ndarray, broken: np.ndarray) -> str | None:
    """Why the runs do not determine the curve (None: they do)."""
    w, b = np.asarray(w_m, dtype=float), np.asarray(broken, dtype=bool)
    if b.all() or not b.any():
        return "all broken" if b.any() else "none broken"
    if w[~b].max() < w[b].min():
        return (f"the outcomes separate (none broken up to {w[~b].max():.4g} J/kg, all from {w[b].min():.4g} J/kg): "
                "W_m,min lies between, f_Mat is not determined; more velocities in between")
    if w[~b].max() == w[b].min():
        # Quasi-separation: both outcomes only at one energy. The likelihood then grows
        # without bound as W_m,min approaches that energy from below and f_Mat grows.
        level = w[b].min()
        below = w[w < level]
        return (f"the outcomes overlap only at {level:.4g} J/kg (none broken below, all broken above): W_m,min "
                f"lies just below it{f' (above {below.max():.4g} J/kg)' if below.size else ''}, f_Mat is not "
                "determined (steeper than any value); more velocities around it")
    return None


def fit_master_curve(w_m: np.ndarray, broken: np.ndarray, size: float, *, impacts: int = 1,
                     resamples: int = 500, rng: np.random.Generator | None = None) -> MasterCurve | None:
    """Fit Vogel and Peukert's curve to runs (mass-specific energy [J/kg], broken) of
    agglomerates of diameter ``size`` [m]; None where the runs do not determine it
    (:func:`why_not_fitted`: all broken, none, or outcomes separated by an energy)."""
    rng = np.random.default_rng(0) if rng is None else rng
    w = np.asarray(w_m, dtype=float)
    b = np.asarray(broken, dtype=bool)
    if why_not_fitted(w, b) is not None:
        return None
    fitted = _fit(w, b, size, impacts)
    if fitted is None:
        return None
    groups = [np.flatnonzero(w == level) for level in np.unique(w)]
    f_values, w_values = [], []
    for _ in range(resamples):
        pick = np.concatenate([rng.choice(g, size=len(g), replace=True) for g in groups])
        if why_not_fitted(w[pick], b[pick]) is not None:
            # The resample's outcomes separate (or are all alike): its likelihood grows
            # without bound as f_Mat does, so the optimiser would stop anywhere; such a
            # resample says "steeper than any finite f_Mat" and is left out (counted).
            continue
        again = _fit(w[pick], b[pick], size, impacts, start=fitted)
        if again is not None:
            f_values.append(again[0])
            w_values.append(again[1])
    interval = (lambda v: (float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5))) if v else (math.nan, math.nan))
    return MasterCurve(fitted[0], fitted[1], interval(f_values), interval(w_values), size, impacts, len(w),
                       len(f_values))
