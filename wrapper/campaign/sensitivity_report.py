"""The report of a sensitivity study: per design point its outputs, per output and factor
SALib's Morris estimates, a mu*-sigma figure per output (``wrapper.campaign.sensitivity``).

Files in the study folder: ``sensitivity.csv`` (``output``, ``factor``, ``mu_star``,
``mu_star_conf``, ``sigma``, ``mu``, ``trajectories``: one row per output and factor; the
estimates in the output's SI unit per the factor's whole range) and
``sensitivity_points.csv`` (one row per design point: its normalised levels, factor values,
runs planned and finished, and outputs); figures in ``report/``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from wrapper.campaign.sensitivity import OUTPUT_UNITS, OUTPUTS, design_points, morris_estimates, point_outputs
from wrapper.fileio import replaced_atomically
from wrapper.statistics.summary import table_markdown

if TYPE_CHECKING:
    from wrapper.campaign.study import Study

SENSITIVITY_CSV = "sensitivity.csv"
POINTS_CSV = "sensitivity_points.csv"
ESTIMATE_COLUMNS = ("output", "factor", "mu_star", "mu_star_conf", "sigma", "mu", "trajectories")


def point_table(study: "Study", table: pd.DataFrame) -> pd.DataFrame:
    """One row per design point: levels (``x_<factor>``), values, ``n_runs``, ``n_done``
    (runs with a result), ``n_ok``, and the outputs (NaN until all its runs have a result)."""
    spec = study.sensitivity_spec
    by_id = table.set_index("run_id") if len(table) else table
    core_mixing = (not study.homogeneous and study.model is None
                   and len(study.selected.get("core_mixing", study.sweep.get("core_mixing", []))) > 1)
    rows = []
    for k, (x, values, point) in enumerate(design_points(study)):
        ids = [run.run_id for run in point.run_plan()]
        present = by_id.loc[[i for i in ids if i in by_id.index]] if len(by_id) else by_id
        ok = present[present["status"] == "ok"] if len(present) else present
        row: dict[str, Any] = {"point": k, "trajectory": k // (len(spec.factors) + 1)}
        row.update({f"x_{f.name}": float(xj) for f, xj in zip(spec.factors, x)})
        row.update(values)
        row.update(n_runs=len(ids), n_done=len(present), n_ok=len(ok))
        outputs = point_outputs(ok.reset_index(), core_mixing) if len(present) == len(ids) else dict.fromkeys(
            OUTPUTS, float("nan"))
        row.update(outputs)
        rows.append(row)
    return pd.DataFrame(rows)


def estimates_table(study: "Study", points: pd.DataFrame) -> pd.DataFrame:
    """SALib's Morris estimates per output and factor from the point table."""
    spec = study.sensitivity_spec
    X = points[[f"x_{f.name}" for f in spec.factors]].to_numpy(dtype=float)
    rows = []
    for output in OUTPUTS:
        res = morris_estimates(spec, X, points[output].to_numpy(dtype=float))
        if res is None:
            continue
        for j, f in enumerate(spec.factors):
            rows.append({"output": output, "factor": f.name, "mu_star": float(res["mu_star"][j]),
                         "mu_star_conf": float(res["mu_star_conf"][j]), "sigma": float(res["sigma"][j]),
                         "mu": float(res["mu"][j]), "trajectories": int(res["trajectories"])})
    return pd.DataFrame(rows, columns=list(ESTIMATE_COLUMNS))


def _write_csv(frame: pd.DataFrame, path: Path) -> None:
    with replaced_atomically(path) as tmp:
        frame.to_csv(tmp, index=False)


def sensitivity_sections(study: "Study", table: pd.DataFrame, out: Path, folder: Path) -> list[str]:
    """Write the two CSV files and the figures; return the REPORT.md lines."""
    from wrapper.statistics.figures import morris_figure

    spec = study.sensitivity_spec
    points = point_table(study, table)
    estimates = estimates_table(study, points)
    _write_csv(points, out / POINTS_CSV)
    _write_csv(estimates, out / SENSITIVITY_CSV)
    complete = int(points.groupby("trajectory")["n_done"].sum().eq(
        points.groupby("trajectory")["n_runs"].sum()).sum())
    lines = ["## Sensitivity screen (Morris's elementary effects, SALib)", "",
             f"{len(spec.factors)} factors, {spec.trajectories} trajectories of {len(spec.factors) + 1} points, "
             f"{spec.levels} levels, design seed {spec.seed}; {complete} of {spec.trajectories} trajectories "
             f"complete. mu* is the mean absolute change of an output when a factor moves over its whole range "
             f"(in the output's unit); sigma their spread (large against mu*: interactions or a non-linear "
             f"effect). Tables: `{SENSITIVITY_CSV}`, `{POINTS_CSV}`.", "",
             "| factor | sets | values |", "|---|---|---|"]
    for f in spec.factors:
        what = (f"x [{f.values[0]:g}, {f.values[1]:g}]" if f.scale else
                f"[{f.values[0]:g}, {f.values[1]:g}]" if f.kind == "range" else ", ".join(map(str, f.values)))
        lines.append(f"| `{f.name}` | {', '.join(f'`{t}`' for t in f.targets)} | {what}"
                     f"{' (log)' if f.log else ''} |")
    lines.append("")
    if estimates.empty:
        lines += ["No trajectory is complete yet (or no output is defined on two): nothing to estimate.", ""]
        return lines
    for output in OUTPUTS:
        rows = estimates[estimates["output"] == output]
        if rows.empty:
            continue
        unit = OUTPUT_UNITS[output]
        png = f"morris_{output}.png"
        morris_figure(estimates, output, unit, folder / png,
                      f"{study.name}: {output} ({int(rows['trajectories'].iloc[0])} trajectories)")
        ranked = rows.sort_values("mu_star", ascending=False)[["factor", "mu_star", "mu_star_conf", "sigma", "mu"]]
        lines += [f"### {output} [{unit}]", "", f"![{output}](report/{png})", "",
                  table_markdown(ranked, ".3g"), ""]
    values = points[["point", *[f.name for f in spec.factors], "n_ok", *OUTPUTS]]
    lines += ["### Design points", "", table_markdown(values, ".3g"), ""]
    return lines

