"""docs/results.md, beyond the paper: what the paper leaves open, screened (the shipped
``open_choices`` sensitivity study, issue 35; docs/sensitivity.md).

``collect_sensitivity(FOLDER, TABLES)`` copies a sensitivity study's ``sensitivity.csv``
and ``sensitivity_points.csv`` (written by ``coreshell study report``) and its study
description to ``TABLES/sensitivity/`` (committed); ``sensitivity_section`` builds the
section from them: per output of interest the factors ranked by Morris's mu*, and over
the design points the range of Table 3's spread and of Figure 5's trend, against the
paper's values.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from wrapper.campaign.runner import load_study
from wrapper.plotting import pyplot, save_png
from wrapper.statistics.summary import table_markdown

FOLDER = "sensitivity"
#: The paper's Table 3 variances of the relative breakage energy (r = 3, 4, 5 mm).
PAPER_VARIANCE = {3e-3: 0.327, 4e-3: 0.277, 5e-3: 0.201}
#: The outputs the section discusses, with their label.
SHOWN = {"relative_energy_variance": "Table 3's spread (variance of the relative energy)",
         "relative_energy_slope_core_mixing": "Figure 5's trend (slope of the mean energy against m_C / mean energy)",
         "breakage_energy": "mean breakage energy [J]", "broken_share": "share broken by the final deformation (35 %)"}


def collect_sensitivity(folder: Path, tables: Path) -> None:
    study = load_study(folder)
    if study.sensitivity is None:
        raise SystemExit(f"{folder}: study {study.name!r} has no [sensitivity] table")
    out = tables / FOLDER
    out.mkdir(parents=True, exist_ok=True)
    for name in ("sensitivity.csv", "sensitivity_points.csv"):
        if not (folder / name).is_file():
            raise SystemExit(f"{folder / name} is missing: run `coreshell study report {folder}` first")
        shutil.copyfile(folder / name, out / f"{study.name}_{name}")
    info = {"study": study.to_dict(), "planned_runs": len(study.run_plan())}
    (out / f"{study.name}.json").write_text(json.dumps(info, indent=1, sort_keys=True) + "\n", encoding="utf-8")


def _figure(estimates: pd.DataFrame, path: Path) -> None:
    """mu* with its 95 % interval per factor for the spread and the trend, side by side."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), dpi=150)
    for ax, output in zip(axes, ("relative_energy_variance", "relative_energy_slope_core_mixing")):
        rows = estimates[estimates.output == output].sort_values("mu_star")
        if rows.empty:
            ax.set_visible(False)
            continue
        y = np.arange(len(rows))
        ax.barh(y, rows.mu_star, xerr=rows.mu_star_conf, color="tab:blue", alpha=0.8, capsize=2)
        ax.plot(rows.sigma, y, "o", color="tab:orange", ms=4, label="sigma")
        ax.set_yticks(y, rows.factor, fontsize=7)
        ax.set_xlabel("mu* (95 % interval) and sigma [-]")
        ax.set_title(SHOWN[output], fontsize=8)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_png(fig, path)


def failure_strain(points: pd.DataFrame, study: dict) -> pd.Series | None:
    """The binder's failure strain sigma / E [-] at each point (where the screen scales the
    strength and Young's modulus), from the study's base values and the factors."""
    binder = study["simulation"]["binder"]
    factors = study["sensitivity"]["factors"]
    if "binder.strength" not in factors or "binder.youngs_modulus" not in factors:
        return None
    return binder["normal_strength"] * points["binder.strength"] / (binder["youngs_modulus"]
                                                                     * points["binder.youngs_modulus"])


def _strain_figure(done: pd.DataFrame, strain: pd.Series, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), dpi=150)
    for ax, (col, label) in zip(axes, (("broken_share", "share broken by 35 %"),
                                       ("relative_energy_variance", "variance of the relative energy"),
                                       ("relative_energy_slope_core_mixing", "slope of the mean energy against m_C / mean"))):
        ax.plot(strain * 100, done[col], "o", ms=4, alpha=0.75)
        ax.set_xlabel("binder failure strain sigma / E [%]")
        ax.set_ylabel(label, fontsize=8)
        if col == "relative_energy_slope_core_mixing":
            ax.axhline(0.0, color="0.5", lw=0.8)
        if col == "relative_energy_variance":
            ax.axhline(0.327, color="tab:red", lw=0.8, ls="--", label="paper, 3 mm")
            ax.legend(fontsize=7)
    fig.tight_layout()
    save_png(fig, path)


def sensitivity_section(tables: Path, images: Path) -> list[str]:
    folder = tables / FOLDER
    names = sorted(p.stem for p in folder.glob("*.json")) if folder.is_dir() else []
    lines: list[str] = []
    for name in names:
        info = json.loads((folder / f"{name}.json").read_text(encoding="utf-8"))
        estimates = pd.read_csv(folder / f"{name}_sensitivity.csv")
        points = pd.read_csv(folder / f"{name}_sensitivity_points.csv")
        spec = info["study"]["sensitivity"]
        k = len(spec["factors"])
        done = points[points.n_done == points.n_runs]
        complete = int((done.groupby("trajectory").size() == k + 1).sum())
        radius = info["study"]["sweep"].get("radius", [None])[0]
        paper = PAPER_VARIANCE.get(radius)
        png = f"results_sensitivity_{name}.png"
        _figure(estimates, images / png)
        var = done.relative_energy_variance.dropna()
        slope = done.relative_energy_slope_core_mixing.dropna()
        runs = int(done.n_runs.sum())
        lines += [
            f"## Beyond the paper: what the paper leaves open, screened (`{name}`)", "",
            f"The shipped sensitivity study `{name}` (docs/sensitivity.md): Morris's elementary effects of {k} "
            f"inputs the paper does not state, or states loosely, on {complete} complete trajectories of "
            f"{k + 1} design points ({len(done)} points, {runs} runs; each point {int(points.n_runs.iloc[0])} runs: "
            f"one {radius * 1e3:g} mm agglomerate per m_C = "
            f"{', '.join(f'{m:g}' for m in info['study']['sweep'].get('core_mixing', []))}, "
            f"{info['study']['directions']} directions, the default model). mu* is the mean absolute change of "
            "an output when one factor moves over its whole range (the others fixed), sigma the spread of those "
            "changes; SALib's estimates with 95 % bootstrap half-widths. Tables: "
            f"`docs/results/{FOLDER}/{name}_sensitivity.csv`, `{name}_sensitivity_points.csv`.", "",
            f"![mu* of the spread and the trend](images/{png})", "",
        ]
        for output, label in SHOWN.items():
            rows = estimates[estimates.output == output].sort_values("mu_star", ascending=False)
            if rows.empty:
                lines += [f"{label}: not estimable yet (fewer than two complete trajectories define it).", ""]
                continue
            top = rows.head(4)[["factor", "mu_star", "mu_star_conf", "sigma", "mu"]]
            values = done[output].dropna()
            lines += [f"**{label}** over the points: {values.min():.3g} to {values.max():.3g} (median "
                      f"{values.median():.3g}); the four largest effects ({int(rows.trajectories.iloc[0])} "
                      "trajectories):", "", table_markdown(top, ".3g"), ""]
        if len(var):
            best = done.loc[var.idxmax()]
            factors = list(spec["factors"])
            at = ", ".join(f"{f} = {best[f]:.3g}" if isinstance(best[f], (int, float, np.floating))
                           else f"{f} = {best[f]}" for f in factors)
            lines += [f"Table 3's spread: the largest variance at any point is {var.max():.3g} "
                      f"({int((var >= 0.2).sum())} of {len(var)} points reach 0.2"
                      + (f"; the paper's {paper:g} at {radius * 1e3:g} mm" if paper else "") + f"), at {at}.", ""]
        if len(slope):
            lines += [f"Figure 5's trend: the energy rises with m_C at {int((slope > 0).sum())} of {len(slope)} "
                      f"points (relative slope {slope.min():.3g} to {slope.max():.3g}; one agglomerate per m_C, "
                      "so a point's slope carries that agglomerate pair's own scatter).", ""]
        strain = failure_strain(done, info["study"])
        if strain is not None and len(done):
            from scipy.stats import spearmanr

            spng = f"results_sensitivity_{name}_strain.png"
            _strain_figure(done, strain, images / spng)
            rows = []
            for col in ("broken_share", "relative_energy_variance", "relative_energy_slope_core_mixing",
                        "breakage_energy", "deformation_at_breakage"):
                ok = done[col].notna()
                if ok.sum() >= 4:
                    rho, p = spearmanr(strain[ok], done.loc[ok, col])
                    rows.append({"output": col, "points": int(ok.sum()), "Spearman rho": rho, "p": p})
            base = info["study"]["simulation"]["binder"]
            lines += [f"The binder's failure strain sigma / E (the paper's {base['normal_strength']:.3g} Pa / "
                      f"{base['youngs_modulus']:.3g} Pa = {100 * base['normal_strength'] / base['youngs_modulus']:.3g} "
                      f"%; the screen's strength and modulus factors move it from "
                      f"{100 * strain.min():.2g} % to {100 * strain.max():.2g} %) against the outputs over the "
                      "finished points (rank correlation):", "",
                      table_markdown(pd.DataFrame(rows), ".3g", {"points": ".0f"}), "",
                      f"![outputs against the failure strain](images/{spng})", ""]
    return lines
