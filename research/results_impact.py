"""docs/results.md, beyond the paper: the shipped impact studies (docs/impact.md).

``collect_impact(folder, tables)`` writes an impact study's finished and failed runs to
``docs/results/impact/<study>.csv`` (one row per impact), its settings to ``<study>.json``
and the final fragment size distribution of every finished run to ``<study>_sizes.csv``
(run_id, velocity [m/s], diameter [m], q3), so that the section and its figures can be
rebuilt from the committed tables without the run folders. ``impact_section(tables,
images)`` gives, per study: the breakage probability S, damage, largest and debris share
and rebound per group (m_C or m) and velocity; Vogel and Peukert's master curve per group
with bootstrap intervals; figures (S against W_m, damage against velocity, fragment sizes);
and what the runs cost. SI units (J/kg, m/s, m; the figures show mm).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from wrapper.campaign.impact_report import (MASTER_CURVE_TEXT, SEED, group_keys, master_curves, per_velocity,
                                            plot_damage, plot_probability, plot_sizes, size_distributions)
from wrapper.campaign.runner import load_study
from wrapper.campaign.study import Study, shipped_studies
from wrapper.campaign.table import study_table
from wrapper.fileio import write_text_atomic
from wrapper.statistics.summary import table_markdown

IMPACT = "impact"  # the sub-folder of docs/results/ with the impact tables
KEEP = ["run_id", "agglomerate", "agglomerate_seed", "radius", "mixing", "core_mixing", "direction_index",
        "status", "velocity", "angle", "mass", "mass_specific_energy", "impact_energy", "peak_force",
        "contact_duration", "rebound_ratio", "rebound_speed_ratio", "broken", "n_fragments", "largest_share",
        "debris_share", "damage_ratio", "n_broken_bonds", "n_bonds", "steps", "stop_reason", "wall_time", "error"]


def collect_impact(folder: Path, tables: Path) -> None:
    study = load_study(folder)
    if study.test != "impact":
        raise SystemExit(f"{folder}: study {study.name!r} is not an impact study")
    out = tables / IMPACT
    out.mkdir(parents=True, exist_ok=True)
    table = study_table(study, folder)
    table = table[table.status.isin(["ok", "failed"])]
    table = table[[c for c in KEEP if c in table]]
    sizes = size_distributions(study, table[table.status == "ok"], folder)
    for frame, path in ((table, out / f"{study.name}.csv"), (sizes, out / f"{study.name}_sizes.csv")):
        tmp = path.with_name(f".{path.name}.tmp")
        frame.to_csv(tmp, index=False)
        tmp.replace(path)
    info = {"study": study.to_dict(), "planned_runs": len(study.run_plan()),
            "full_study_runs": len(Study.from_toml(study.name).run_plan()) if study.name in shipped_studies() else None}
    write_text_atomic(out / f"{study.name}.json", json.dumps(info, indent=1, sort_keys=True) + "\n")


def impact_section(tables: Path, images: Path) -> list[str]:
    folder = tables / IMPACT
    names = sorted(p.stem for p in folder.glob("*.json")) if folder.is_dir() else []
    if not names:
        return []
    lines = ["## Beyond the paper: impact", "",
             "The second stressing test (docs/impact.md): each agglomerate thrown at a fixed steel plane at a "
             "velocity v, along one of its directions, in the default model (MUSEN's bond and rolling compiled "
             "into LAMMPS); the outcome when the spheres have left the target and no bond has broken for 0.1 ms. "
             "Broken: the paper's criterion on the fragments at the end (at least 2 fragments of 4 spheres or "
             "more, the largest at most 90 % of the volume). W_m = v^2/2 is the mass-specific impact energy.", ""]
    for name in names:
        info = json.loads((folder / f"{name}.json").read_text(encoding="utf-8"))
        runs = pd.read_csv(folder / f"{name}.csv")
        ok = runs[runs.status == "ok"].copy()
        ok["broken"] = ok.broken.astype(bool)
        study = info["study"]
        keys = group_keys(study["sweep"], ok)
        wall = float(ok.wall_time.sum())
        full = info.get("full_study_runs")
        lines += [f"### `{name}`", "",
                  f"{len(ok)} finished runs ({int((runs.status == 'failed').sum())} failed) of the "
                  f"{info['planned_runs']} of this subset (`--agglomerates {study['agglomerates']}` of the "
                  + (f"shipped study's {full} runs" if full else "study") + f"; directions per agglomerate: "
                  f"{len(study['direction_subset']) if study.get('direction_subset') else study['directions']}), "
                  f"agglomerates of radius {ok.radius.iloc[0] * 1e3:g} mm; the runs' wall time {wall / 3600:.2f} h, "
                  f"{wall / max(len(ok), 1):.0f} s per impact"
                  + (f", so about {wall / max(len(ok), 1) * full / 3600:.1f} h of one worker for the full study"
                     if full else "") + " (an upper bound of the cost: these runs shared the machine's two cores "
                  "with other studies).", ""]
        per = per_velocity(ok, keys)
        lines += [table_markdown(per, ".4g"), ""]
        fits = master_curves(ok, keys, np.random.default_rng(SEED))
        table = pd.DataFrame([f[0] for f in fits])
        lines += [MASTER_CURVE_TEXT, "", table_markdown(table, ".4g"), ""]
        plot_probability(fits, keys, images / f"results_{name}_probability.png")
        plot_damage(per, keys, images / f"results_{name}_damage.png")
        lines += [f"![breakage probability, {name}](images/results_{name}_probability.png)", "",
                  f"![damage ratio, {name}](images/results_{name}_damage.png)", ""]
        sizes_path = folder / f"{name}_sizes.csv"
        if sizes_path.is_file():
            sizes = pd.read_csv(sizes_path)
            first = fits[0][2].run_id if fits else []
            if plot_sizes(sizes[sizes.run_id.isin(set(first))], images / f"results_{name}_sizes.png"):
                label = fits[0][0] if fits else {}
                group = ", ".join(f"{k} = {label[k]:g}" for k in keys) or "all runs"
                lines += [f"Fragment size distributions (cumulative volume share against the volume-equivalent "
                          f"diameter) of the runs with {group} at the lowest, middle and highest velocity:", "",
                          f"![fragment sizes, {name}](images/results_{name}_sizes.png)", ""]
    return lines
