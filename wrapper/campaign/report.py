"""``coreshell study report DIR``: the figures and tables of a study and its REPORT.md.

What is drawn depends on what the study varies:

* core mixing ratio (core-shell): Figure 5 (means per agglomerate against m_C);
* overall mixing ratio of homogeneous agglomerates: Figure 6 (optionally with a core-shell
  study's means over it, ``compare``);
* ten or more directions: Figure 7 (directions, dot size by energy) and Figure 8 (mark
  correlation) for each agglomerate (the first three);
* always: the agglomerate means (CSV and Markdown) and the relative breakage energy
  statistics per radius (the paper's Table 3).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wrapper.campaign.runner import load_study, study_counts
from wrapper.campaign.table import study_table
from wrapper.fileio import write_text_atomic
from wrapper.statistics import agglomerate_means, default_bandwidth, mark_correlation, relative_energy_statistics
from wrapper.statistics import figures
from wrapper.statistics.summary import TABLE3_FORMATS, table_markdown

REPORT_MD = "REPORT.md"
KEEP = ("radius", "mixing", "core_mixing", "shell_mixing", "core_radius", "agglomerate_seed")


def study_report(out_dir: str | Path, compare: str | Path | None = None) -> Path:
    """Write ``DIR/report/`` (figures, tables) and ``DIR/REPORT.md``; return the latter."""
    out = Path(out_dir)
    study = load_study(out)
    table = study_table(study, out)
    counts = study_counts(study, out)
    folder = out / "report"
    folder.mkdir(exist_ok=True)
    lines = _header(study, counts)
    ok = table[table["status"] == "ok"] if len(table) else table
    if len(ok) == 0 and study.sensitivity is None:
        lines.append("No finished run yet.")
        report = out / REPORT_MD
        write_text_atomic(report, "\n".join(lines) + "\n")
        return report

    if study.sensitivity is not None:
        # Its runs are those of many mini-studies: means over all of them mean nothing;
        # the screen's outputs per point and the estimates per factor do.
        from wrapper.campaign.sensitivity_report import sensitivity_sections

        lines += sensitivity_sections(study, table, out, folder)
        return _finish(pd.DataFrame(), counts, lines, out, title="")
    if study.test == "impact":
        from wrapper.campaign.impact_report import impact_sections

        lines += impact_sections(study, ok, out, folder)
        shown = ok[["agglomerate", *[k for k in ("radius", "core_mixing", "mixing") if k in ok], "velocity",
                    "broken", "damage_ratio", "largest_share", "debris_share", "rebound_ratio"]]
        return _finish(shown, counts, lines, out, title="Runs (SI units: m/s, shares)")
    if study.model is not None:
        return _model_report(study, ok, counts, folder, lines, out)
    return _paper_report(study, ok, counts, folder, lines, out, compare)


def _header(study, counts: dict[str, Any]) -> list[str]:
    """The report's first lines: the study's size, its runs, what it sweeps, its test's settings."""
    if study.test == "impact":
        test = (f"Impact: {_settings_line(study.simulation.impact.to_dict())}; swept: "
                + (", ".join(f"`{k}` = {v}" for k, v in study.settings_sweep.items()) or "nothing") + ".")
    else:
        test = f"Compression: {_settings_line(study.simulation.compression.to_dict())}."
    return [
        f"# Study `{study.name}`",
        "",
        f"{study.agglomerates} agglomerate(s) per parameter set, {len(study.direction_indices)} direction(s) "
        f"each{'' if study.direction_subset is None else f' (of the study{chr(39)}s {study.directions})'}; "
        f"master seed {study.seed}.",
        f"Runs: {counts['planned']} planned, {counts['finished']} finished, {counts['failed']} failed, "
        f"{counts['missing']} missing.",
        "",
        "Swept: " + (", ".join(f"`{k}` = {v}" for k, v in (*study.sweep.items(), *study.settings_sweep.items())
                              if len(v) > 1) or "nothing"),
        "",
        test,
        "",
    ]


def _paper_report(study, ok: pd.DataFrame, counts: dict[str, Any], folder: Path, lines: list[str], out: Path,
                  compare: str | Path | None) -> Path:
    """A study of the paper's model: its figures 5-8 and Table 3, where the study has what
    they need, and the agglomerate means."""
    means = agglomerate_means(ok, keep=KEEP).sort_values(["radius", "mixing", "core_mixing", "agglomerate_seed"])
    means.to_csv(folder / "agglomerate_means.csv", index=False)
    n_broken = int(ok["broken"].sum())
    lines += [f"Broken: {n_broken} of {len(ok)} finished runs (the others reached the final "
              "deformation unbroken and are left out of the means).", ""]

    if not study.homogeneous and means["core_mixing"].nunique() > 1:
        figures.figure5(means, folder / "figure5.png")
        lines += ["## Breakage against the core mixing ratio (Figure 5)", "", "![Figure 5](report/figure5.png)", ""]
    if study.homogeneous and means["mixing"].nunique() > 1:
        core_shell = None
        if compare is not None:
            other = load_study(compare)
            other_table = study_table(other, Path(compare))
            core_shell = agglomerate_means(other_table[other_table["status"] == "ok"], keep=KEEP)
        figures.figure6(means, folder / "figure6.png", core_shell=core_shell)
        lines += ["## Homogeneous agglomerates (Figure 6)", "", "![Figure 6](report/figure6.png)", ""]
    if len(study.direction_indices) >= 10:
        lines += _anisotropy_sections(ok, folder)
    if n_broken:
        stats = relative_energy_statistics(ok, group="radius")
        figures.write_table3(stats, folder)
        lines += ["## Relative breakage energy (Table 3)", "",
                  "Energy of each direction / mean energy of its agglomerate, pooled per radius [m].", "",
                  table_markdown(stats, formats=TABLE3_FORMATS), ""]

    shown = means[["agglomerate", *[k for k in ("radius", "mixing", "core_mixing") if k in means],
                   "n_directions", "n_broken", "breakage_energy", "breakage_force", "deformation_at_breakage"]]
    return _finish(shown, counts, lines, out)


def _anisotropy_sections(ok: pd.DataFrame, folder: Path) -> list[str]:
    """Figures 7 (the energy over the directions) and 8 (its mark correlation) of the first
    three agglomerates."""
    lines = ["## Anisotropy (Figures 7 and 8)", ""]
    r = np.linspace(0.0, math.pi / 2, 200)
    for n, (agg, group) in enumerate(ok.groupby("agglomerate", sort=False)):
        if n >= 3:
            break
        d = group[["direction_x", "direction_y", "direction_z"]].to_numpy()
        e = group["breakage_energy"].to_numpy(dtype=float)
        figures.figure7(d, e, folder / f"figure7_{agg}.png")
        lines += [f"Agglomerate `{agg}` ({len(group)} directions, {int(group['broken'].sum())} broken):", "",
                  f"![Figure 7](report/figure7_{agg}.png)"]
        broken = np.isfinite(e)
        if broken.sum() >= 10:
            h = default_bandwidth(2 * int(broken.sum()))
            theta = mark_correlation(d[broken], e[broken], r, h)
            figures.figure8(r, theta, folder / f"figure8_{agg}.png", h)
            pd.DataFrame({"r_rad": r, "theta": theta}).to_csv(folder / f"mark_correlation_{agg}.csv", index=False)
            lines.append(f"![Figure 8](report/figure8_{agg}.png)")
        lines.append("")
    return lines


def _model_report(study, ok: pd.DataFrame, counts: dict[str, Any], folder: Path, lines: list[str],
                  out: Path) -> Path:
    """The report of a study of a general model: for every swept path, the agglomerate
    means against it (a value's index where the values are tables, listed below it)."""
    swept = [path for path, values in study.sweep.items() if len(values) > 1]
    means = agglomerate_means(ok, keep=("radius", "agglomerate_seed", *study.sweep)).sort_values(
        [*study.sweep, "agglomerate_seed"])
    means.to_csv(folder / "agglomerate_means.csv", index=False)
    n_broken = int(ok["broken"].sum())
    lines += [f"Broken: {n_broken} of {len(ok)} finished runs (the others reached the final "
              "deformation unbroken and are left out of the means).", ""]
    for k, path in enumerate(swept):
        values = study.sweep[path]
        indexed = study.sweep_indexed(path)
        png = f"sweep_{k}.png"
        figures.sweep_figure(means, path, (f"{path} (index)" if indexed else path), folder / png,
                             f"{study.name}: {len(means)} agglomerates")
        lines += [f"## Breakage against `{path}`", "", f"![{path}](report/{png})", ""]
        if indexed:
            lines += ["| index | value |", "|---|---|"]
            lines += [f"| {i} | `{json.dumps(v)}` |" for i, v in enumerate(values)]
            lines.append("")
    shown = means[["agglomerate", *study.sweep, "n_directions", "n_broken", "breakage_energy", "breakage_force",
                   "deformation_at_breakage"]]
    return _finish(shown, counts, lines, out)


def _finish(shown: pd.DataFrame, counts: dict[str, Any], lines: list[str], out: Path,
            title: str = "Means per agglomerate (SI units: J, N, -)") -> Path:
    """The means table and the failed runs at the end of REPORT.md, written atomically."""
    if title:
        lines += [f"## {title}", "", table_markdown(shown, ".4g"), ""]
    if counts["failed_runs"]:
        lines += ["## Failed runs", ""]
        lines += [f"- `{run_id}`: {err[0] if err else ''}" for run_id, err in counts["failed_runs"][:50]]
        lines.append("")
    report = out / REPORT_MD
    write_text_atomic(report, "\n".join(lines) + "\n")
    return report


def _settings_line(compression: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {v}" for k, v in compression.items() if v is not None)
