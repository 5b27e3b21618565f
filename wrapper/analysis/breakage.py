"""Breakage of one compression run (paper, Section 4.1).

From the recorded force curve, the initial bond network and the broken-bond times:

* fragments at every recorded sample (intact bonds = initial bonds minus those broken at
  or before the sample's step), computed for all samples at once by adding the broken
  bonds back in reverse time order with a union-find;
* the agglomerate is broken at the **first sample** with at least two non-debris
  fragments (>= 4 spheres) the largest of which holds at most 90 % of the agglomerate's
  volume (the sum of all sphere volumes);
* deformation and displacement at that sample; breakage force = the maximum platen force
  up to it; breakage energy = the integral of that force over the platen displacement
  from 0 to it (trapezoidal rule on the samples).

The force is the moving (top) platen's by default (``platen="bottom"`` or ``"mean"`` are
the alternatives). A run that never breaks is reported as unbroken, with the breakage
characteristics ``None``, never zero.

How the bonds failed (:func:`failure_counts`): the broken bonds counted per failure mode
(``normal``, ``shear``, ``both``: the criterion of MUSEN's bond that broke each,
``broken_bonds.csv``) and per region pair of their spheres (core-core, core-shell,
shell-shell; any shell of a model with several counts as shell), over the bonds broken at
or before the breakage sample (at the end of the run where it did not break, as
``n_broken_bonds``) and at or before the force peak (``*_at_peak``, ``None`` where it did
not break, as ``deformation_at_peak``; ``n_broken_bonds_at_peak`` all bonds broken by then). A count is ``None`` where a bond it would count
has no mode (a bond model that does not record it) or no region (agglomerate unknown).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from wrapper.analysis.fragments import MAX_LARGEST_FRACTION, MIN_FRAGMENT_PARTICLES, fragment_labels, largest_within
from wrapper.errors import ParameterError
from wrapper.run.outputs import BrokenBonds, ForceCurve

PLATENS = ("top", "bottom", "mean")


@dataclass(frozen=True)
class FragmentHistory:
    """Per sample: non-debris fragment count, largest fragment's volume fraction, broken."""

    n_fragments: np.ndarray
    largest_fraction: np.ndarray
    broken: np.ndarray
    n_broken_bonds: np.ndarray


def fragment_history(
    n_particles: int,
    bonds: np.ndarray,
    volumes: np.ndarray,
    broken_sample: np.ndarray,
    n_samples: int,
    *,
    min_particles: int = MIN_FRAGMENT_PARTICLES,
    max_largest_fraction: float = MAX_LARGEST_FRACTION,
) -> FragmentHistory:
    """Fragment state at every sample.

    Parameters
    ----------
    n_particles : number of spheres.
    bonds : (m, 2) initial bonds (sphere indices).
    volumes : (n,) sphere volumes [m^3].
    broken_sample : (m,) index of the first sample at which each bond counts as broken
        (``n_samples`` or more: never broken within the record).
    n_samples : number of samples.
    """
    bonds = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
    broken_sample = np.asarray(broken_sample, dtype=np.int64)
    total = float(np.sum(volumes))
    final = broken_sample >= n_samples
    labels = fragment_labels(n_particles, bonds[final])

    # Union-find over the final fragments, adding back bonds in reverse order of breaking.
    n_comp = int(labels.max()) + 1 if n_particles else 0
    parent = list(range(n_comp))
    size = np.bincount(labels, minlength=n_comp).tolist()
    vol = np.bincount(labels, weights=volumes, minlength=n_comp).tolist()
    count = sum(1 for s in size if s >= min_particles)
    largest = max((v for s, v in zip(size, vol) if s >= min_particles), default=0.0)

    def find(a: int) -> int:
        root = a
        while parent[root] != root:
            root = parent[root]
        while parent[a] != root:
            parent[a], a = root, parent[a]
        return root

    order = np.argsort(broken_sample, kind="stable")
    ks = broken_sample[order]
    ai, bi = labels[bonds[order, 0]].tolist(), labels[bonds[order, 1]].tolist()
    n_frag = np.empty(n_samples, dtype=np.int64)
    frac = np.empty(n_samples)
    n_broken = np.empty(n_samples, dtype=np.int64)
    pos = int(np.searchsorted(ks, n_samples, side="left"))  # bonds broken within the record
    for k in range(n_samples - 1, -1, -1):
        n_frag[k] = count
        frac[k] = largest / total if total > 0 else 0.0
        n_broken[k] = pos
        # Bonds that break at sample k were intact at sample k - 1.
        while pos > 0 and ks[pos - 1] == k:
            pos -= 1
            ra, rb = find(ai[pos]), find(bi[pos])
            if ra == rb:
                continue
            if size[ra] >= min_particles:
                count -= 1
            if size[rb] >= min_particles:
                count -= 1
            if size[ra] < size[rb]:
                ra, rb = rb, ra
            parent[rb] = ra
            size[ra] += size[rb]
            vol[ra] += vol[rb]
            if size[ra] >= min_particles:
                count += 1
                largest = max(largest, vol[ra])
    broken = (n_frag >= 2) & largest_within(frac, max_largest_fraction)
    return FragmentHistory(n_fragments=n_frag, largest_fraction=frac, broken=broken, n_broken_bonds=n_broken)


@dataclass(frozen=True)
class Breakage:
    """Breakage characteristics of one run (SI units: m, -, N, J, s).

    ``breakage_*`` are the paper's: at the first sample where the fragments meet the
    criterion (force: the largest up to then). ``deformation_at_peak`` and
    ``energy_at_peak`` are taken at that largest force instead (the primary breakage point
    of many experimental studies), so the work done after the peak and before the
    fragments separate is ``breakage_energy - energy_at_peak``.
    """

    broken: bool
    deformation_at_breakage: float | None
    displacement_at_breakage: float | None
    time_at_breakage: float | None
    breakage_force: float | None
    breakage_energy: float | None
    deformation_at_peak: float | None
    energy_at_peak: float | None
    n_fragments: int
    largest_fragment_fraction: float
    n_broken_bonds: int
    n_bonds: int
    peak_force: float
    final_deformation: float
    platen: str
    min_fragment_particles: int = MIN_FRAGMENT_PARTICLES
    max_largest_fraction: float = MAX_LARGEST_FRACTION
    # How the bonds failed (module docstring): counts at breakage (end of run where unbroken)
    n_broken_normal: int | None = None
    n_broken_shear: int | None = None
    n_broken_both: int | None = None
    n_broken_core_core: int | None = None
    n_broken_core_shell: int | None = None
    n_broken_shell_shell: int | None = None
    # ... and at the force peak (None where unbroken), with all bonds broken by then
    n_broken_bonds_at_peak: int | None = None
    n_broken_normal_at_peak: int | None = None
    n_broken_shear_at_peak: int | None = None
    n_broken_both_at_peak: int | None = None
    n_broken_core_core_at_peak: int | None = None
    n_broken_core_shell_at_peak: int | None = None
    n_broken_shell_shell_at_peak: int | None = None
    # The energy budget at the peak and at breakage (wrapper.analysis.energy's keys, flat in
    # to_dict); None where the run folder has none
    budget: dict[str, float | None] | None = None

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data.update(data.pop("budget") or {})
        data["units"] = "SI: deformation -, displacement m, time s, force N, energy J"
        data["fragments_at"] = "breakage" if self.broken else "end of run"
        return data


#: The failure modes of broken_bonds.csv and the region pairs the counts distinguish.
FAILURE_MODES = ("normal", "shear", "both")
REGION_PAIRS = ("core_core", "core_shell", "shell_shell")
#: The keys of the counts at breakage (Breakage's attributes); at the peak each + "_at_peak".
FAILURE_KEYS = (*(f"n_broken_{m}" for m in FAILURE_MODES), *(f"n_broken_{p}" for p in REGION_PAIRS))


def region_pair(region_i: str, region_j: str) -> str:
    """``core_core``, ``core_shell`` or ``shell_shell`` for the regions of a bond's two
    spheres (particles.csv names; every shell<k> is a shell), "" where one is unknown."""
    if not region_i or not region_j:
        return ""
    cores = (region_i == "core") + (region_j == "core")
    return REGION_PAIRS[2 - cores]


def failure_counts(broken: BrokenBonds, counted: np.ndarray) -> dict[str, int | None]:
    """The bonds of ``broken`` where ``counted`` (a boolean mask) per failure mode and per
    region pair (the keys of FAILURE_KEYS); a group's counts are None where a counted bond
    lacks what it needs (its mode, its regions)."""
    counted = np.asarray(counted, dtype=bool)
    modes = broken.mode_names[counted]
    pairs = [region_pair(a, b) for a, b in zip(broken.region_i[counted], broken.region_j[counted])]
    known_modes = bool(np.all(modes != ""))
    known_pairs = all(pairs)
    counts: dict[str, int | None] = {}
    for mode in FAILURE_MODES:
        counts[f"n_broken_{mode}"] = int(np.sum(modes == mode)) if known_modes else None
    for pair in REGION_PAIRS:
        counts[f"n_broken_{pair}"] = sum(1 for p in pairs if p == pair) if known_pairs else None
    return counts


def platen_force(curve: ForceCurve, platen: str = "top") -> np.ndarray:
    if platen not in PLATENS:
        raise ParameterError(f"platen must be one of {', '.join(PLATENS)}, got {platen!r}")
    if platen == "top":
        return curve.force_top
    if platen == "bottom":
        return curve.force_bottom
    return 0.5 * (curve.force_top + curve.force_bottom)


def breakage_energy(displacement: np.ndarray, force: np.ndarray, upto: int) -> float:
    """Integral of the force [N] over the displacement [m] from sample 0 to ``upto`` [J]."""
    d, f = displacement[: upto + 1], force[: upto + 1]
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(d)))


def analyze_breakage(
    curve: ForceCurve,
    broken: BrokenBonds,
    bonds: np.ndarray,
    volumes: np.ndarray,
    *,
    platen: str = "top",
    max_largest_fraction: float = MAX_LARGEST_FRACTION,
) -> tuple[Breakage, FragmentHistory]:
    """Breakage characteristics from a force curve, broken bonds and the initial network
    (``max_largest_fraction``: the paper's 0.9 unless a study of the criterion moves it)."""
    force = platen_force(curve, platen)
    n = len(volumes)
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(np.sort(bonds, axis=1))}
    broken_sample = np.full(len(bonds), len(curve), dtype=np.int64)
    sample_of = np.searchsorted(curve.step, broken.step, side="left")
    lo, hi = np.minimum(broken.i, broken.j), np.maximum(broken.i, broken.j)
    for a, b, k in zip(lo.tolist(), hi.tolist(), sample_of.tolist()):
        key = index.get((a, b))
        if key is None:
            raise ParameterError(f"broken bond ({a}, {b}) is not a bond of the agglomerate")
        broken_sample[key] = min(broken_sample[key], k)
    history = fragment_history(n, bonds, volumes, broken_sample, len(curve), max_largest_fraction=max_largest_fraction)
    hits = np.flatnonzero(history.broken)
    k = int(hits[0]) if len(hits) else None
    at = k if k is not None else len(curve) - 1
    peak = int(np.argmax(force[: k + 1])) if k is not None else None
    # How the bonds failed, up to the breakage sample (the end where unbroken; the bonds
    # history.n_broken_bonds counts) and up to the peak.
    failures = failure_counts(broken, sample_of <= at)
    if peak is not None:
        failures.update({f"{key}_at_peak": value for key, value in failure_counts(broken, sample_of <= peak).items()})
        failures["n_broken_bonds_at_peak"] = int(history.n_broken_bonds[peak])
    result = Breakage(
        broken=k is not None,
        deformation_at_breakage=float(curve.deformation[k]) if k is not None else None,
        displacement_at_breakage=float(curve.displacement[k]) if k is not None else None,
        time_at_breakage=float(curve.time[k]) if k is not None else None,
        breakage_force=float(force[peak]) if peak is not None else None,
        breakage_energy=breakage_energy(curve.displacement, force, k) if k is not None else None,
        deformation_at_peak=float(curve.deformation[peak]) if peak is not None else None,
        energy_at_peak=breakage_energy(curve.displacement, force, peak) if peak is not None else None,
        n_fragments=int(history.n_fragments[at]),
        largest_fragment_fraction=float(history.largest_fraction[at]),
        n_broken_bonds=int(history.n_broken_bonds[at]),
        n_bonds=len(bonds),
        peak_force=float(np.max(force)),
        final_deformation=float(curve.deformation[-1]),
        platen=platen,
        max_largest_fraction=max_largest_fraction,
        **failures,
    )
    return result, history


def sphere_volumes(radii: np.ndarray) -> np.ndarray:
    return 4.0 / 3.0 * math.pi * np.asarray(radii, dtype=float) ** 3
