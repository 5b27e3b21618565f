"""Two runs of the same compression side by side (e.g. LAMMPS against MUSEN).

A run folder is read from what every engine's folder holds: ``force.csv``,
``broken_bonds.csv`` and ``breakage.json`` (``coreshell analyze``). The comparison gives
the force curve's RMS difference from the reference up to the reference's force peak,
relative to that peak, and the ratios (run / reference) of the peak force, the paper's
breakage characteristics (deformation, force, energy) and the number of bonds broken up to
breakage. SI units.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from wrapper.errors import DataError
from wrapper.run.outputs import FORCE_CSV, read_broken_csv

BREAKAGE_JSON = "breakage.json"
#: Characteristics compared as ratios run / reference (keys of breakage.json): the peak
#: force, the paper's breakage characteristics, and deformation and energy at the force
#: peak (which do not hinge on the moment the largest fragment falls below 90 %).
RATIO_KEYS = ("peak_force", "deformation_at_breakage", "breakage_force", "breakage_energy",
              "deformation_at_peak", "energy_at_peak")


@dataclass(frozen=True)
class RunCurves:
    """What the comparison needs of a run folder."""

    displacement: np.ndarray  # m, platen travel
    force: np.ndarray  # N, compressive load on the upper (moving) platen
    broken_time: np.ndarray  # s, time of each broken bond
    breakage: dict  # breakage.json

    @property
    def broken_at_breakage(self) -> int | None:
        """Bonds broken up to the moment of breakage (None if the run did not break)."""
        t = self.breakage.get("time_at_breakage")
        return None if t is None else int(np.sum(self.broken_time <= t * (1 + 1e-12)))


def _csv(path: Path, columns: tuple[str, ...]) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise DataError(f"{path} is missing")
    with path.open(encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    missing = [c for c in columns if c not in header]
    if missing:
        raise DataError(f"{path}: no column {', '.join(missing)}")
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise DataError(f"{path}: {exc}") from None
    data = data.reshape(-1, len(header))
    return {c: data[:, header.index(c)] for c in columns}


def read_run_curves(run_dir: str | Path) -> RunCurves:
    """Force curve, broken bonds and breakage.json of an analysed run folder."""
    run_dir = Path(run_dir)
    path = run_dir / BREAKAGE_JSON
    if not path.is_file():
        raise DataError(f"{path} is missing: run `coreshell analyze {run_dir}` first")
    breakage = json.loads(path.read_text(encoding="utf-8"))
    if breakage.get("platen", "top") != "top":
        raise DataError(f"{path}: analysed on the {breakage['platen']} platen; compare the top one")
    force = _csv(run_dir / FORCE_CSV, ("displacement", "force_top"))
    return RunCurves(force["displacement"], force["force_top"], read_broken_csv(run_dir).time, breakage)


@dataclass(frozen=True)
class Comparison:
    """A run against a reference run (ratios are run / reference)."""

    rms_to_peak: float  # RMS force difference up to the reference's peak / that peak [-]
    peak_force: float
    deformation_at_breakage: float | None
    breakage_force: float | None
    breakage_energy: float | None
    broken_at_breakage: float | None  # ratio of the bonds broken up to breakage
    deformation_at_peak: float | None = None
    energy_at_peak: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)


def _ratio(a, b) -> float | None:
    if a is None or b is None or b == 0:
        return None
    return float(a) / float(b)


def compare_runs(run: RunCurves, reference: RunCurves) -> Comparison:
    """Compare ``run`` with ``reference`` (see the module docstring).

    The RMS difference is taken at the reference's samples from the start to its force
    peak (the largest force up to breakage, or of the whole run if it did not break), the
    run's force interpolated linearly in platen travel.
    """
    if len(reference.force) < 2 or len(run.force) < 2:
        raise DataError("a force curve needs at least two samples")
    end = len(reference.force)
    t_break = reference.breakage.get("displacement_at_breakage")
    if reference.breakage.get("broken") and t_break is not None:
        end = int(np.searchsorted(reference.displacement, t_break, side="right"))
    peak = int(np.argmax(reference.force[:max(end, 1)]))
    x = reference.displacement[: peak + 1]
    ours = np.interp(x, run.displacement, run.force)
    rms = float(np.sqrt(np.mean((ours - reference.force[: peak + 1]) ** 2)) / reference.force[peak])
    values = {k: _ratio(run.breakage.get(k), reference.breakage.get(k)) for k in RATIO_KEYS}
    return Comparison(
        rms_to_peak=rms,
        peak_force=values["peak_force"],
        deformation_at_breakage=values["deformation_at_breakage"],
        breakage_force=values["breakage_force"],
        breakage_energy=values["breakage_energy"],
        broken_at_breakage=_ratio(run.broken_at_breakage, reference.broken_at_breakage),
        deformation_at_peak=values["deformation_at_peak"],
        energy_at_peak=values["energy_at_peak"],
    )
