"""``fragments.json`` and ``fragments.png`` of a run folder, compression or impact.

For an impact run (``run.json`` ``test = "impact"``): the fragments at the end with their
size distribution (``wrapper.analysis.fragment_sizes``), the damage ratio, the debris
share, the paper's breakage decision, the target's peak load and contact duration, the
mass-specific impact energy ``W_m = v^2/2`` [J/kg] and the largest fragment's rebound:
the velocity of its centre of mass along the target's normal over the impact velocity
(``rebound_ratio``; > 0 away from the target) and its speed over the impact velocity.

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

from wrapper.analysis.fragment_sizes import FragmentReport, fragment_report, fragment_velocity
from wrapper.errors import DataError
from wrapper.fileio import json_text, write_text_atomic
from wrapper.plotting import pyplot, save_png
from wrapper.run.folder import read_run_record
from wrapper.run.lammps.deck import DATA_NAME
from wrapper.run.outputs import BROKEN_CSV, read_data_file

FRAGMENTS_JSON = "fragments.json"
FRAGMENTS_PNG = "fragments.png"


def _intact_at(bonds: np.ndarray, broken: pd.DataFrame, time: float | None) -> np.ndarray:
    """Mask of the bonds intact at ``time`` [s] (None: at the end)."""
    gone = broken if time is None else broken[broken.time <= time * (1 + 1e-12)]
    lost = set(zip(gone.i.astype(int), gone.j.astype(int)))
    return np.array([(int(a), int(b)) not in lost for a, b in bonds], dtype=bool)


def analyze_fragments(run_dir: str | Path, *, plot: bool = True) -> dict[str, Any]:
    """Write ``fragments.json`` (and ``fragments.png``) of a run folder; return the dict."""
    run_dir = Path(run_dir)
    record = read_run_record(run_dir)
    if record.get("status") != "ok":
        raise DataError(f"{run_dir} holds a failed run: nothing to analyse")
    data = read_data_file(run_dir / DATA_NAME)
    density = float(record["settings"]["particles"]["density"])
    broken = pd.read_csv(run_dir / BROKEN_CSV)
    mass = float(density * np.sum(4.0 / 3.0 * np.pi * data.radii**3))
    if record.get("test") == "impact":
        result, positions, report = _impact(run_dir, record, data, broken, density, mass)
    else:
        result, positions, report = _compression(run_dir, record, data, broken, density, mass)
    write_text_atomic(run_dir / FRAGMENTS_JSON, json_text(result))
    if plot:
        plot_fragments(report, positions, data.radii, run_dir / FRAGMENTS_PNG, title=_title(result))
    return result


def _impact(run_dir: Path, record: dict, data, broken: pd.DataFrame, density: float, mass: float):
    from wrapper.run.lammps.impact import FINAL_CSV, IMPACT_CSV

    meta = record["deck"]
    final = pd.read_csv(run_dir / FINAL_CSV)
    load = pd.read_csv(run_dir / IMPACT_CSV)
    report = fragment_report("end", float(record["simulated_time"]), data.bonds,
                             _intact_at(data.bonds, broken, None), data.radii, density)
    v_largest = fragment_velocity(report, 0, final.mass.to_numpy(), final[["vx", "vy", "vz"]].to_numpy())
    touching = load.target_contacts > 0
    contact = float(load.time[touching].max() - load.time[touching].min()) if touching.any() else 0.0
    result = {
        "test": "impact",
        "velocity": meta["velocity"],
        "angle": meta["angle"],
        "mass": mass,
        "mass_specific_energy": 0.5 * meta["velocity"] ** 2,
        "impact_energy": 0.5 * mass * meta["velocity"] ** 2,
        "peak_force": float(load.force_target.max()),
        "contact_duration": contact,
        "rebound_ratio": float(v_largest[2] / meta["velocity"]),
        "rebound_speed_ratio": float(np.linalg.norm(v_largest) / meta["velocity"]),
        "largest_fragment_velocity": v_largest.tolist(),
        "stop_reason": record.get("stop_reason"),
        "end": report.to_dict(),
        "units": "SI: velocity m/s, angle degree, mass kg, energy J, mass-specific energy J/kg, force N, time s",
    }
    positions = final[["x", "y", "z"]].to_numpy()
    return result, positions, report


def _compression(run_dir: Path, record: dict, data, broken: pd.DataFrame, density: float, mass: float):
    from wrapper.analysis.run_analysis import BREAKAGE_JSON, analyze_run

    path = run_dir / BREAKAGE_JSON
    breakage = json.loads(path.read_text()) if path.is_file() else analyze_run(run_dir, plot=False).to_dict()
    end_time = float(pd.read_csv(run_dir / "force.csv").time.iloc[-1])
    end = fragment_report("end", end_time, data.bonds, _intact_at(data.bonds, broken, None), data.radii, density)
    result: dict[str, Any] = {"test": "compression", "mass": mass, "end": end.to_dict()}
    report = end
    if breakage.get("broken"):
        t = float(breakage["time_at_breakage"])
        at = fragment_report("breakage", t, data.bonds, _intact_at(data.bonds, broken, t), data.radii, density)
        result["breakage"] = at.to_dict()
        result["breakage_energy_per_mass"] = float(breakage["breakage_energy"]) / mass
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
