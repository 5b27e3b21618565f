"""docs/results.md, beyond the paper: radial gradients against the core-shell step of the
same overall mixing ratio (the shipped ``gradient`` study, issue 17)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from results_tables import CHARS, fmt
from results_tests import welch
from wrapper.plotting import pyplot, save_png
from wrapper.statistics import agglomerate_means
from wrapper.statistics.summary import table_markdown

#: The index of the study's "gradient" values (wrapper/campaign/studies/gradient.toml).
VARIANTS = {0: ("linear, large inside", "falling", 0.25), 1: ("step, large inside", "falling", 0.25),
            2: ("linear, large outside", "rising", 0.75), 3: ("step, large outside", "rising", 0.75)}
PANELS = [("breakage_energy", "breakage energy [mJ]", 1e3), ("breakage_force", "breakage force [N]", 1.0),
          ("deformation_at_breakage", "deformation at breakage [%]", 100.0)]


def gradient_section(data: dict[str, pd.DataFrame], images: Path) -> list[str]:
    """Markdown lines of the gradient study, if ``data`` has it: per variant the agglomerate
    means of the breakage characteristics, and each linear gradient against its step."""
    runs = data.get("gradient")
    if runs is None or "gradient" not in runs:
        return []
    ok = runs[runs.status == "ok"]
    means = agglomerate_means(ok, keep=["gradient"])
    rows = []
    for index, (label, direction, m) in VARIANTS.items():
        g = means[means.gradient == index]
        row = {"variant": f"{index}: {label}", "m": m, "agglomerates": len(g), "runs": int(g.n_directions.sum()),
               "broken": int(g.n_broken.sum())}
        for c in CHARS:
            row[c] = g[c].mean()
            row[f"{c}_se"] = g[c].std(ddof=1) / np.sqrt(len(g)) if len(g) > 1 else float("nan")
        rows.append(row)
    comparisons = []
    for linear, step in ((0, 1), (2, 3)):
        a, b = means[means.gradient == linear], means[means.gradient == step]
        for c in CHARS:
            w = welch(a[c], b[c])
            comparisons.append({"m": VARIANTS[linear][2], "characteristic": c, "linear / step": w["ratio"],
                                "Welch p": w["p"], "agglomerates": f"{w['n_a']} vs {w['n_b']}"})
    _figure(means, images / "results_gradient.png")
    return [
        "## Beyond the paper: a radial gradient against the core-shell step", "",
        "The shipped `gradient` study (`wrapper/campaign/studies/gradient.toml`, in the retired driver-side musen profile: the table was made at commit ab63582): the paper's "
        "agglomerate with the large spheres' volume fraction falling linearly from 1 at the centre to 0 at "
        "the surface (overall m = 0.25), or rising from 0 to 1 (m = 0.75), each beside the sharp core-shell "
        "step of the same m (boundary at 2.52 mm). Means over the agglomerates of each variant (each "
        "agglomerate: the mean over its broken directions), with standard errors (SI units).", "",
        table_markdown(pd.DataFrame(rows), ".3g", {"agglomerates": ".0f", "runs": ".0f", "broken": ".0f"}), "",
        "Each linear gradient against its step (ratio of the means; Welch's test on the agglomerate means; "
        "different agglomerates, so not paired):", "",
        table_markdown(pd.DataFrame(comparisons), ".3g"), "",
        "![gradient against step](images/results_gradient.png)", "",
        f"Does a gradient break like the step it replaces? With {len(means)} agglomerates the answer rests on "
        f"{int(ok.broken.sum())} broken runs: see the ratios and their p-values above "
        f"(energy, m = 0.25: {fmt(comparisons[0]['linear / step'])}, p = {fmt(comparisons[0]['Welch p'])}; "
        f"m = 0.75: {fmt(comparisons[len(CHARS)]['linear / step'])}, p = {fmt(comparisons[len(CHARS)]['Welch p'])}).",
        "",
    ]


def _figure(means: pd.DataFrame, path: Path) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), dpi=150)
    labels = [VARIANTS[k][0] for k in sorted(VARIANTS)]
    for ax, (col, label, scale) in zip(axes, PANELS):
        for k in sorted(VARIANTS):
            g = means[means.gradient == k]
            colour = "tab:blue" if VARIANTS[k][1] == "falling" else "tab:orange"
            marker = "o" if k % 2 == 0 else "s"
            ax.plot(np.full(len(g), k), g[col] * scale, marker, color=colour, alpha=0.8)
            if len(g):
                ax.plot([k - 0.2, k + 0.2], [g[col].mean() * scale] * 2, "-", color=colour)
        ax.set_xticks(range(len(labels)))
        ax.set_xticklabels(labels, rotation=20, fontsize=7)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.suptitle("Radial gradient (circles) against the core-shell step (squares) of the same m", fontsize=10)
    fig.tight_layout()
    return save_png(fig, path)
