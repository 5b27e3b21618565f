"""``fragments.json`` and ``fragments.png`` of a run folder, compression or impact.

For an impact run (``run.json`` ``test = "impact"``): the fragments at the end with their
size distribution (``wrapper.analysis.fragment_sizes``), the damage ratio, the debris
share, the paper's breakage decision, the target's peak load and contact duration, the
mass-specific impact energy ``W_m = v^2/2`` [J/kg] and the largest fragment's rebound:
the velocity of its centre of mass along the target's normal over the impact velocity
(``rebound_ratio``; > 0 away from the target) and its speed over the impact velocity; and
where the deck recorded it, the energy budget at the peak load and at the end
(``wrapper.analysis.energy``: ``budget_peak_*``, ``budget_end_*``; energy.png).

For a compression run: the fragments at the end and, where it broke, at breakage (the
first sample the paper's criterion holds, as ``breakage.json``), and the mass-specific
breakage energy [J/kg] (the breakage energy over the agglomerate's mass).

The picture: the spheres coloured by fragment (the largest eight in colours, the rest
grey; an impact's at their final positions, a compression's where they started), and the
fragment size distribution. SI units.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wrapper.analysis.energy import impact_budget, run_budget
from wrapper.analysis.fragment_sizes import FragmentReport, fragment_report, fragment_velocity
from wrapper.analysis.run_state import RUN_JSON, check_finished, read_run_json
from wrapper.errors import DataError, ParameterError
from wrapper.fileio import json_text, write_text_atomic
from wrapper.plotting import pyplot, save_png
from wrapper.run.datafile import DATA_NAME, read_data_file
from wrapper.run.outputs import (
    FINAL_COLUMNS,
    FINAL_CSV,
    FORCE_CSV,
    IMPACT_COLUMNS,
    IMPACT_CSV,
    read_broken_csv,
    read_force_csv,
    read_table,
)

FRAGMENTS_JSON = "fragments.json"
FRAGMENTS_PNG = "fragments.png"


def _intact_at(bonds: np.ndarray, broken: pd.DataFrame, time: float | None) -> np.ndarray:
    """Mask of the bonds intact at ``time`` [s] (None: at the end)."""
    gone = broken if time is None else broken[broken.time <= time * (1 + 1e-12)]
    lost = set(zip(gone.i.astype(int), gone.j.astype(int)))
    return np.array([(int(a), int(b)) not in lost for a, b in bonds], dtype=bool)


def _number(record: dict, path: Path, *keys: str) -> float:
    """A finite number of ``record`` (read from ``path``) at ``record[keys[0]][keys[1]]...``,
    else DataError."""
    value: Any = record
    for key in keys:
        value = value.get(key) if isinstance(value, dict) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise DataError(f"{path} is corrupt: {'.'.join(keys)} must be a finite number, got {value!r}")
    return float(value)


def record_density(run_dir: str | Path, record: dict) -> float:
    """The particles' density [kg/m^3] a run's ``run.json`` records (DataError if none)."""
    path = Path(run_dir) / RUN_JSON
    density = _number(record, path, "settings", "particles", "density")
    if density <= 0:
        raise DataError(f"{path} is corrupt: settings.particles.density must be > 0, got {density!r}")
    return density


def _frame(array: np.ndarray, columns: tuple[str, ...]) -> pd.DataFrame:
    return pd.DataFrame(array, columns=list(columns))


def analyze_fragments(run_dir: str | Path, *, plot: bool = True, partial: bool = False) -> dict[str, Any]:
    """Write ``fragments.json`` (and ``fragments.png``) of a run folder; return the dict.

    A stage folder or a run whose status is not ``ok`` raises
    :class:`~wrapper.errors.DataError` unless ``partial``: then it is analysed as far as
    it got and fragments.json says ``"partial": true``. Corrupt or empty outputs raise
    DataError before anything is written."""
    run_dir = Path(run_dir)
    result, positions, report, data = _fragments(run_dir, partial)
    write_text_atomic(run_dir / FRAGMENTS_JSON, json_text(result))
    if plot:
        plot_fragments(report, positions, data.radii, run_dir / FRAGMENTS_PNG, title=_title(result))
        if result["test"] == "impact":
            plot_impact_budget(run_dir)
    return result


def plot_impact_budget(run_dir: Path) -> Path | None:
    """energy.png of an impact run: its budget against the time, the peak target load
    marked (None, nothing drawn, where the folder records no budget)."""
    from wrapper.analysis.energy import impact_peak_sample, plot_budget
    from wrapper.run.energy import ENERGY_PNG

    budget = run_budget(run_dir, "impact")
    if budget is None:
        return None
    load = _frame(read_table(run_dir / IMPACT_CSV, IMPACT_COLUMNS, what="sample"), IMPACT_COLUMNS)
    peak = impact_peak_sample(budget, load.time.to_numpy(), load.force_target.to_numpy())
    return plot_budget(budget, run_dir / ENERGY_PNG, marks={"peak load": peak},
                       title="energy budget of the impact (input: the initial kinetic energy)")


def read_impact_fragments(run_dir: str | Path) -> dict[str, Any]:
    """The fragments of a finished impact run folder as :func:`analyze_fragments` finds
    them, from its output files, writing nothing (``study reanalyze``). A folder that is
    not an impact run raises :class:`~wrapper.errors.DataError`."""
    run_dir = Path(run_dir)
    record = read_run_json(run_dir)
    if record is not None and record.get("test") != "impact":
        raise DataError(f"{run_dir / RUN_JSON} is not that of an impact run")
    return _fragments(run_dir, False)[0]


def _fragments(run_dir: Path, partial: bool):
    record = read_run_json(run_dir)
    if record is None:
        raise ParameterError(f"{run_dir / RUN_JSON} is missing: not a run folder")
    is_partial = check_finished(run_dir, record, partial)
    data = read_data_file(run_dir / DATA_NAME)
    density = record_density(run_dir, record)
    broken = read_broken_csv(run_dir).frame()
    mass = float(density * np.sum(4.0 / 3.0 * np.pi * data.radii**3))
    if record.get("test") == "impact":
        result, positions, report = _impact(run_dir, record, data, broken, density, mass)
    else:
        result, positions, report = _compression(run_dir, record, data, broken, density, mass, partial)
    if is_partial:
        result["partial"] = True
    return result, positions, report, data


def _impact(run_dir: Path, record: dict, data, broken: pd.DataFrame, density: float, mass: float):
    source = run_dir / RUN_JSON
    velocity, angle = _number(record, source, "deck", "velocity"), _number(record, source, "deck", "angle")
    if velocity <= 0:
        raise DataError(f"{source} is corrupt: deck.velocity must be > 0, got {velocity!r}")
    final = _frame(read_table(run_dir / FINAL_CSV, FINAL_COLUMNS, what="sphere"), FINAL_COLUMNS)
    if not np.array_equal(final.id.to_numpy(), np.arange(len(data.radii))):
        raise DataError(f"{run_dir / FINAL_CSV}: ids must run 0 to {len(data.radii) - 1}, one row per sphere of "
                        f"{DATA_NAME}")
    load = _frame(read_table(run_dir / IMPACT_CSV, IMPACT_COLUMNS, what="sample"), IMPACT_COLUMNS)
    # A run that did not finish records no simulated time: its last sample's.
    end_time = (_number(record, source, "simulated_time") if record.get("status") == "ok"
                else float(load.time.iloc[-1]))
    report = fragment_report("end", end_time, data.bonds, _intact_at(data.bonds, broken, None), data.radii, density)
    v_largest = fragment_velocity(report, 0, final.mass.to_numpy(), final[["vx", "vy", "vz"]].to_numpy())
    touching = load.target_contacts > 0
    contact = float(load.time[touching].max() - load.time[touching].min()) if touching.any() else 0.0
    result = {
        "test": "impact",
        "velocity": velocity,
        "angle": angle,
        "mass": mass,
        "mass_specific_energy": 0.5 * velocity ** 2,
        "impact_energy": 0.5 * mass * velocity ** 2,
        "peak_force": float(load.force_target.max()),
        "contact_duration": contact,
        "rebound_ratio": float(v_largest[2] / velocity),
        "rebound_speed_ratio": float(np.linalg.norm(v_largest) / velocity),
        "largest_fragment_velocity": v_largest.tolist(),
        "stop_reason": record.get("stop_reason"),
        "end": report.to_dict(),
        "units": "SI: velocity m/s, angle degree, mass kg, energy J, mass-specific energy J/kg, force N, time s",
    }
    budget = run_budget(run_dir, "impact")
    if budget is not None:  # the energy budget at the peak load and at the end (wrapper.analysis.energy)
        result.update(impact_budget(budget, load.time.to_numpy(), load.force_target.to_numpy()))
    positions = final[["x", "y", "z"]].to_numpy()
    return result, positions, report


def _compression(run_dir: Path, record: dict, data, broken: pd.DataFrame, density: float, mass: float,
                 partial: bool = False):
    from wrapper.analysis.run_analysis import BREAKAGE_JSON, analyze_run

    end_time = float(read_force_csv(run_dir)[-1, 0]) if (run_dir / FORCE_CSV).is_file() else None
    path = run_dir / BREAKAGE_JSON
    if path.is_file():
        try:
            breakage = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise DataError(f"{path} is corrupt: not valid JSON (run `coreshell analyze` again after "
                            f"removing it)") from None
        if not isinstance(breakage, dict):
            raise DataError(f"{path} is corrupt: a JSON object was expected")
    else:
        breakage = analyze_run(run_dir, plot=False, partial=partial).to_dict()
    if end_time is None:  # force.csv written just now, by the analysis
        end_time = float(read_force_csv(run_dir)[-1, 0])
    end = fragment_report("end", end_time, data.bonds, _intact_at(data.bonds, broken, None), data.radii, density)
    result: dict[str, Any] = {"test": "compression", "mass": mass, "end": end.to_dict()}
    report = end
    if breakage.get("broken"):
        t = _number(breakage, path, "time_at_breakage")
        at = fragment_report("breakage", t, data.bonds, _intact_at(data.bonds, broken, t), data.radii, density)
        result["breakage"] = at.to_dict()
        result["breakage_energy_per_mass"] = _number(breakage, path, "breakage_energy") / mass
        report = at
    result["units"] = "SI: mass kg, energy per mass J/kg, time s"
    return result, data.positions, report


def _title(result: dict) -> str:
    if result["test"] == "impact":
        end = result["end"]
        return (f"impact at {result['velocity']:g} m/s: {end['n_fragments']} fragments, largest "
                f"{100 * end['largest_share']:.0f} %, damage {end['damage_ratio']:.2f}")
    moment = result.get("breakage", result["end"])
    return (f"compression, at {moment['moment']}: {moment['n_fragments']} fragments, largest "
            f"{100 * moment['largest_share']:.0f} %")


def plot_fragments(report: FragmentReport, positions: np.ndarray, radii: np.ndarray, path: Path, *,
                   title: str = "") -> Path:
    """Spheres coloured by fragment (x-z view) beside the fragment size distribution."""
    plt = pyplot()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9.6, 4.2), dpi=150)
    colours = plt.get_cmap("tab10").colors
    labels = report.labels
    order = np.argsort(positions[:, 1])  # draw back to front
    colour = [colours[labels[k]] if labels[k] < 8 else (0.7, 0.7, 0.7) for k in order]
    # Marker diameters in points: the axes are about 3.3 inches tall for the extent shown.
    span = max(float(np.ptp(positions[:, 2])), float(np.ptp(positions[:, 0]))) + 4 * float(radii.max())
    points_per_m = 72.0 * 3.3 / span
    ax.scatter(positions[order, 0] * 1e3, positions[order, 2] * 1e3, s=(2 * radii[order] * points_per_m) ** 2,
               c=colour, edgecolors="none")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("z [mm]")
    ax.set_title(title, fontsize=8)
    d, q3 = report.distribution()
    ax2.step(d * 1e3, q3, where="post", color="tab:blue")
    ax2.set_xscale("log")
    ax2.set_xlabel("fragment size, volume-equivalent diameter [mm]")
    ax2.set_ylabel("cumulative volume share Q3")
    ax2.set_ylim(0, 1.02)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    return save_png(fig, path)
