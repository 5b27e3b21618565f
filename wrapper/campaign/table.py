"""The study table: one row per planned run that has a result (SI units).

Columns: ``run_id``, ``study``, ``agglomerate`` (its key), ``agglomerate_seed``, every
agglomerate parameter (``radius`` [m], ``mixing``, ``core_mixing``, ``shell_mixing``,
``r_large`` [m], ``r_small`` [m], ``density``, ``binder``, ``bond_radius_ratio``,
``core_radius`` [m]), ``direction_index``, ``direction_x/y/z`` (unit vector in the
agglomerate's frame), ``status``, ``broken``, ``deformation_at_breakage`` [-],
``displacement_at_breakage`` [m], ``time_at_breakage`` [s], ``breakage_force`` [N],
``breakage_energy`` [J], ``deformation_at_peak`` [-] and ``energy_at_peak`` [J] (at the
largest force before breakage), ``n_fragments``, ``largest_fragment_fraction``,
``n_broken_bonds``, how those bonds failed (counts: ``n_broken_normal``,
``n_broken_shear``, ``n_broken_both`` per failure mode, the criterion of MUSEN's bond that
broke each; ``n_broken_core_core``, ``n_broken_core_shell``, ``n_broken_shell_shell`` per
region pair of their spheres; at breakage, or at the end where unbroken, as
``n_broken_bonds``; each again with ``_at_peak``, at the largest force before breakage,
with ``n_broken_bonds_at_peak`` all bonds broken by then;
empty where unknown: a bond model that records no modes, ``wrapper.analysis.breakage``),
``peak_force`` [N], ``final_deformation``, the energy budget at breakage (at the end where
unbroken; empty where the run folder records none, ``wrapper.analysis.energy``):
``budget_breakage_work`` [J], the platen work, and each term's share of it [-],
``budget_breakage_<term>_share`` for the bonds' and contacts' elastic energy, the kinetic
energy, normal damping, tangential damping with sliding, rolling, the broken bonds'
energy and the residual (``bond_elastic``, ``contact_elastic``, ``kinetic``,
``damping_normal``, ``damping_tangential_sliding``, ``rolling``, ``broken_bond_energy``,
``residual``; empty where the model does not report the term), ``agglomerate_mass`` [kg]
(its spheres' volume from ``summary.json`` times the particle density),
``breakage_energy_per_mass`` [J/kg], ``steps``, ``stopped_early``, ``wall_time`` [s],
``error``. Written by the coordinator, as
``results.csv`` and ``results.parquet``, each atomically through a temporary file of its
own, both rebuilt from the runs' results on disk while the table's lock is held: with
several coordinators on one folder the two files always come from the same rebuild, and
the last rebuild is as new as any.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from wrapper.analysis.breakage import FAILURE_KEYS
from wrapper.analysis.energy import budget_keys
from wrapper.campaign.store import item_lock, read_result
from wrapper.campaign.task import IMPACT_BUDGET_KEYS, IMPACT_END_KEYS, IMPACT_KEYS
from wrapper.errors import DataError
from wrapper.fileio import replaced_atomically

if TYPE_CHECKING:
    from wrapper.campaign.study import Study

RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"
BREAKAGE_KEYS = ("broken", "deformation_at_breakage", "displacement_at_breakage", "time_at_breakage",
                 "breakage_force", "breakage_energy", "deformation_at_peak", "energy_at_peak", "n_fragments",
                 "largest_fragment_fraction", "n_broken_bonds", "peak_force", "final_deformation",
                 *FAILURE_KEYS, "n_broken_bonds_at_peak", *(f"{key}_at_peak" for key in FAILURE_KEYS),
                 *budget_keys("breakage"))
#: Counts that may be unknown (None): integer columns with missing values (pandas Int64).
COUNT_KEYS = (*FAILURE_KEYS, "n_broken_bonds_at_peak", *(f"{key}_at_peak" for key in FAILURE_KEYS))
# Floats (None where a run did not break: NaN in the table); the others are bool or int.
#: The columns of an impact study (besides the agglomerate's and the run's): SI units,
#: velocity [m/s], angle [degree], mass [kg], mass_specific_energy W_m = v^2/2 [J/kg],
#: impact_energy [J], peak_force [N], contact_duration [s], the largest fragment's
#: rebound_ratio and rebound_speed_ratio, the fragments at the end, and the energy budget at
#: the end (``budget_end_work`` [J], the initial kinetic energy; ``budget_end_<term>_share``).
IMPACT_COLUMNS = (*IMPACT_KEYS, *IMPACT_END_KEYS, *IMPACT_BUDGET_KEYS)
FLOAT_KEYS = (*(k for k in BREAKAGE_KEYS if k not in ("broken", "n_fragments", "n_broken_bonds", *COUNT_KEYS)),
              "core_radius", "wall_time", "agglomerate_mass", "breakage_energy_per_mass")


def _agglomerate_mass(folder: Path, density: float, cache: dict) -> float | None:
    """Mass [kg] of an agglomerate folder's spheres (None where it has no summary)."""
    if folder not in cache:
        try:
            cache[folder] = density * float(json.loads((folder / "summary.json").read_text())["particle_volume"])
        except (OSError, KeyError, ValueError):
            cache[folder] = None
    return cache[folder]


def study_rows(study: "Study", out: Path) -> list[dict[str, Any]]:
    rows = []
    masses: dict[Path, float | None] = {}
    density = study.simulation.particles.density
    for run in study.run_plan():
        result = read_result(out / run.folder)
        if result is None:
            continue
        agg = run.agglomerate
        row: dict[str, Any] = {"run_id": run.run_id, "study": study.name, "agglomerate": agg.key,
                               "agglomerate_seed": agg.seed}
        if study.model is None:
            row.update(agg.parameters.to_dict())
        else:  # a general model: its radius and the swept values (an index where not a number)
            row["radius"] = agg.parameters.radius
            row.update({path: study.sweep_column(path, v) for path, v in agg.values.items()})
        row.update(direction_index=run.direction_index, direction_x=run.direction[0],
                   direction_y=run.direction[1], direction_z=run.direction[2],
                   status=result.get("status", "failed"))
        row.update(run.settings_values)  # the swept settings ("impact.velocity", ...)
        if study.test == "impact":
            summary = result.get("impact") or {}
            for key in IMPACT_COLUMNS:
                row[key] = summary.get(key)
            row["broken"] = bool(summary.get("broken", False))
            how_it_ended = "stop_reason"
        else:
            breakage = result.get("breakage") or {}
            for key in BREAKAGE_KEYS:
                row[key] = breakage.get(key)
            row["broken"] = bool(breakage.get("broken", False))
            mass = _agglomerate_mass(out / agg.folder, density, masses)
            row["agglomerate_mass"] = mass
            energy = breakage.get("breakage_energy")
            row["breakage_energy_per_mass"] = energy / mass if energy is not None and mass else None
            how_it_ended = "stopped_early"
        row.update({"steps": result.get("steps"), how_it_ended: result.get(how_it_ended),
                    "wall_time": result.get("wall_time"),
                    "error": ((result.get("error") or "").splitlines() or [""])[0]})
        rows.append(row)
    return rows


def study_table(study: "Study", out: Path) -> pd.DataFrame:
    frame = pd.DataFrame(study_rows(study, Path(out)))
    for key in FLOAT_KEYS:
        if key in frame:
            frame[key] = pd.to_numeric(frame[key], errors="coerce").astype(float)
    for key in COUNT_KEYS:
        if key in frame:
            frame[key] = pd.to_numeric(frame[key], errors="coerce").astype("Int64")
    return frame


def write_table(study: "Study", out: Path) -> pd.DataFrame:
    """Rebuild the study table from the results in ``out``; write both files; return it."""
    out = Path(out)
    with item_lock(out / RESULTS_CSV):
        frame = study_table(study, out)
        with replaced_atomically(out / RESULTS_CSV) as tmp:
            frame.to_csv(tmp, index=False)
        with replaced_atomically(out / RESULTS_PARQUET) as tmp:
            frame.to_parquet(tmp, index=False)
    return frame


#: At the largest force before breakage (columns of BREAKAGE_KEYS and attributes of Breakage).
PEAK_KEYS = ("energy_at_peak", "deformation_at_peak")


def fill_peak_characteristics(table: pd.DataFrame, study: "Study", out: Path) -> pd.DataFrame:
    """Deformation [-] and energy [J] at the force peak for broken runs analysed before
    those columns existed (NaN in ``table``), in place: the run folders under ``out`` are
    analysed again (nothing is written), and each must reproduce its stored breakage
    energy, else :class:`DataError`. Returns ``table``."""
    from wrapper.analysis.run_analysis import read_breakage

    for key in PEAK_KEYS:
        if key not in table:
            table[key] = np.nan
    todo = table.index[(table.status == "ok") & table.broken.astype(bool) & table.energy_at_peak.isna()]
    if todo.empty:  # the usual case: no run plan to build
        return table
    folders = {run.run_id: run.folder for run in study.run_plan()}
    for i in todo:
        run_id = table.at[i, "run_id"]
        result = read_breakage(Path(out) / folders[run_id]).result
        if not np.isclose(result.breakage_energy, table.at[i, "breakage_energy"], rtol=1e-9):
            raise DataError(f"{out}: run {run_id} no longer gives its stored breakage energy")
        table.loc[i, list(PEAK_KEYS)] = [getattr(result, key) for key in PEAK_KEYS]
    return table
