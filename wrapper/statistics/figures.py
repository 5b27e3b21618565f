"""The paper's figures from study tables (matplotlib, PNG).

* :func:`figure5`: breakage energy, deformation at breakage and breakage force against
  the core mixing ratio, one point per agglomerate mean;
* :func:`figure6`: the same against the overall mixing ratio for homogeneous agglomerates
  (optionally with the core-shell means for comparison);
* :func:`figure7`: compression directions on the half sphere, dot size by breakage energy;
* :func:`figure8`: the mark correlation function up to pi/2;
* :func:`write_table3`: the relative breakage energy statistics as CSV and Markdown.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from wrapper.fileio import write_text_atomic
from wrapper.plotting import pyplot, save_png
from wrapper.statistics.summary import TABLE3_FORMATS, table_markdown

PANELS = (
    ("breakage_energy", "breakage energy [mJ]", 1e3),
    ("deformation_at_breakage", "deformation at breakage [%]", 1e2),
    ("breakage_force", "breakage force [N]", 1.0),
)


def _three_panels(means: pd.DataFrame, x: str, xlabel: str, path: Path, title: str,
                  overlay: pd.DataFrame | None = None, overlay_x: str | None = None,
                  overlay_label: str = "") -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), dpi=150)
    for ax, (col, label, scale) in zip(axes, PANELS):
        ax.plot(means[x], means[col] * scale, "o", ms=4, color="tab:blue", alpha=0.8, label="agglomerate mean")
        grouped = means.groupby(x)[col].mean() * scale
        ax.plot(grouped.index, grouped.values, "-", color="tab:blue", lw=1, alpha=0.6)
        if overlay is not None and len(overlay):
            ax.plot(overlay[overlay_x], overlay[col] * scale, "s", ms=4, color="tab:orange",
                    alpha=0.8, label=overlay_label)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_png(fig, path)


def figure5(means: pd.DataFrame, path: str | Path) -> Path:
    """Characteristics against the core mixing ratio m_C (one point per agglomerate)."""
    n = int(means["n_directions"].sum()) if "n_directions" in means else len(means)
    return _three_panels(means, "core_mixing", "core mixing ratio $m_C$", Path(path),
                         f"Core-shell agglomerates ({len(means)} agglomerates, {n} runs)")


def sweep_figure(means: pd.DataFrame, x: str, xlabel: str, path: str | Path, title: str) -> Path:
    """Characteristics against any swept parameter ``x`` (one point per agglomerate)."""
    return _three_panels(means, x, xlabel, Path(path), title)


def figure6(means: pd.DataFrame, path: str | Path, core_shell: pd.DataFrame | None = None) -> Path:
    """Characteristics of homogeneous agglomerates against the overall mixing ratio m.

    ``core_shell`` (agglomerate means with ``core_mixing``) is drawn over it at m = m_C.
    """
    n = int(means["n_directions"].sum()) if "n_directions" in means else len(means)
    return _three_panels(means, "mixing", "mixing ratio $m$", Path(path),
                         f"Homogeneous agglomerates ({len(means)} agglomerates, {n} runs)",
                         overlay=core_shell, overlay_x="core_mixing", overlay_label="core-shell at $m_C$")


def figure7(directions: np.ndarray, energies: np.ndarray, path: str | Path) -> Path:
    """Directions on the half sphere (equal-area projection), dot area by breakage energy."""
    plt = pyplot()
    d = np.asarray(directions, dtype=float)
    d = np.where(d[:, 2:3] < 0, -d, d)  # d and -d are the same experiment
    e = np.asarray(energies, dtype=float)
    # Lambert azimuthal equal-area projection of the upper half sphere onto a disc.
    scale = np.sqrt(2.0 / (1.0 + d[:, 2]))
    x, y = d[:, 0] * scale, d[:, 1] * scale
    fig, ax = plt.subplots(figsize=(5.5, 5.5), dpi=150)
    ok = np.isfinite(e)
    size = 400.0 * e[ok] / np.nanmax(e) if ok.any() else []
    sc = ax.scatter(x[ok], y[ok], s=size, c=e[ok] * 1e3, cmap="viridis", alpha=0.8, edgecolors="k", linewidths=0.3)
    if (~ok).any():
        ax.plot(x[~ok], y[~ok], "x", color="tab:red", label="not broken")
        ax.legend(fontsize=8)
    ax.add_patch(plt.Circle((0, 0), math.sqrt(2.0), fill=False, color="k", lw=0.8))
    ax.set_xlim(-1.5, 1.5)
    ax.set_ylim(-1.5, 1.5)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title(f"{len(d)} compression directions (equal-area view from +z)", fontsize=9)
    fig.colorbar(sc, ax=ax, shrink=0.7, label="breakage energy [mJ]")
    fig.tight_layout()
    return save_png(fig, path)


def figure8(r: np.ndarray, theta: np.ndarray, path: str | Path, bandwidth: float | None = None) -> Path:
    """The estimated mark correlation function against the angle [rad], up to pi/2."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.8), dpi=150)
    ax.plot(r, theta, color="tab:blue")
    ax.axhline(0.0, color="k", lw=0.8, ls="--")
    ax.set_xlim(0, math.pi / 2)
    ax.set_xlabel("angular distance r [rad]")
    ax.set_ylabel(r"mark correlation $\hat\theta(r)$")
    if bandwidth is not None:
        ax.set_title(f"Epanechnikov kernel, h = {bandwidth:.3f} rad", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_png(fig, path)


def write_table3(stats: pd.DataFrame, folder: str | Path, name: str = "table3") -> tuple[Path, Path]:
    """Write the relative breakage energy statistics as ``name.csv`` and ``name.md``."""
    folder = Path(folder)
    csv_path, md_path = folder / f"{name}.csv", folder / f"{name}.md"
    write_text_atomic(csv_path, stats.to_csv(index=False))
    write_text_atomic(md_path, table_markdown(stats, formats=TABLE3_FORMATS))
    return csv_path, md_path


def morris_figure(estimates: pd.DataFrame, output: str, unit: str, path: Path, title: str = "") -> Path:
    """Morris's mu*-sigma plane of one output: a point per factor (mu* with its 95 %
    bootstrap interval), labelled; the lines sigma = 0.1 mu* and sigma = mu* separate
    nearly linear effects from interacting or non-linear ones (Morris 1991; Campolongo et
    al. 2007). ``estimates``: the ``sensitivity.csv`` rows of that output."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.6, 4.4), dpi=150)
    rows = estimates[estimates["output"] == output]
    ax.errorbar(rows["mu_star"], rows["sigma"], xerr=rows["mu_star_conf"], fmt="o", ms=5, color="tab:blue",
                ecolor="tab:blue", elinewidth=0.8, capsize=2, alpha=0.85)
    for _, row in rows.iterrows():
        ax.annotate(str(row["factor"]), (row["mu_star"], row["sigma"]), textcoords="offset points",
                    xytext=(4, 3), fontsize=7)
    top = float(max(rows["mu_star"].max(), rows["sigma"].max(), 0.0)) * 1.15 or 1.0
    line = np.linspace(0.0, top, 2)
    ax.plot(line, line, ":", color="0.5", lw=0.8, label="sigma = mu*")
    ax.plot(line, 0.1 * line, "--", color="0.7", lw=0.8, label="sigma = 0.1 mu*")
    ax.set_xlim(0.0, top)
    ax.set_ylim(0.0, top)
    ax.set_xlabel(f"mu* (mean |elementary effect| over the factor's range) [{unit}]")
    ax.set_ylabel(f"sigma [{unit}]")
    ax.set_title(title or output, fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return save_png(fig, path)
