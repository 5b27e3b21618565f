"""docs/results.md, the anisotropy section: the breakage energy over 100 directions of one
agglomerate (the paper's Figure 7) and its mark correlation function (Figure 8), with a
permutation test at small angles for every characteristic."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from results_tables import ALPHA, SEED, fmt, profile_label
from wrapper.plotting import pyplot, save_png
from wrapper.statistics import figures, mark_permutation_test
from wrapper.statistics.summary import table_markdown


def anisotropy_section(data: dict[str, pd.DataFrame], images: Path, permutations: int,
                       variants: dict[str, tuple[pd.DataFrame, dict]] | None = None) -> tuple[list[dict], list[str]]:
    """(findings, Markdown lines) of the anisotropy study, if ``data`` has it; ``variants``
    (name -> (runs, info), as ``load_variants`` gives them) adds the marks table of every
    variant of the study (e.g. the same directions in another compression profile)."""
    findings: list[dict] = []
    detail: list[str] = []
    if "anisotropy" in data:
        runs = data["anisotropy"]
        ok = runs[(runs.status == "ok") & runs.broken]
        for agg, g in ok.groupby("agglomerate"):
            d, e = directions_and_energies(g)
            figures.figure7(d, e, images / "results_figure7.png")
            if len(g) >= 10:
                r = ANGLES
                test = energy_mark_test(d, e, permutations)
                figure_mark(r, test, images / "results_figure8.png")
                findings.append({"finding": "mark correlation positive at small angles, falling to 0",
                                 "our result": f"mean theta over r <= {test['small_angle']:.2f} rad = "
                                               f"{test['statistic']:.3f}, permutation p = {test['p_value']:.3g} "
                                               f"(h = {test['bandwidth']:.3f} rad); theta at pi/2 = "
                                               f"{fmt(test['theta'][-1], '.3f')}",
                                 "n": f"{len(g)} directions, 1 agglomerate",
                                 "verdict": ("reproduced" if test["p_value"] < ALPHA and test["statistic"] > 0
                                             else "not resolved at this sample size")})
                cv = float(np.std(e, ddof=1) / np.mean(e))
                detail += ["## Anisotropy of one agglomerate, m_C = 0.3 (Figures 7 and 8)", "",
                           f"{len(g)} directions; breakage energy {np.mean(e) * 1e3:.1f} mJ mean, coefficient of "
                           f"variation {cv:.2f}. Permutation test with {permutations} shuffles (seed {SEED}).", "",
                           "![Figure 7](images/results_figure7.png)", "", "![Figure 8](images/results_figure8.png)", ""]
                detail += other_marks_section(g, d, r, permutations, test)
            break
        for name, (vruns, info) in sorted((variants or {}).items()):
            if info["study"]["name"] == "anisotropy":
                detail += variant_marks_section(name, vruns, info, permutations)
    return findings, detail


def variant_marks_section(name: str, runs: pd.DataFrame, info: dict, permutations: int) -> list[str]:
    """The marks table of a variant of the anisotropy study (its first agglomerate, as for
    the study's own), so that the mark correlation can be read in both compression models
    side by side."""
    ok = runs[(runs.status == "ok") & runs.broken]
    for _, g in ok.groupby("agglomerate"):
        if len(g) < 10:
            return []
        d, e = directions_and_energies(g)
        test = energy_mark_test(d, e, permutations)
        return ([f"The same {len(g)} directions in the variant `{name}` (profile `{profile_label(name, info)}`): breakage "
                 f"energy {np.mean(e) * 1e3:.1f} mJ mean, coefficient of variation "
                 f"{np.std(e, ddof=1) / np.mean(e):.2f}; energy mark correlation at small angles "
                 f"{test['statistic']:.3f} (p = {test['p_value']:.3g}).", ""]
                + other_marks_section(g, d, ANGLES, permutations, test))
    return []


ANGLES = np.linspace(0.0, math.pi / 2, 60)  # where the mark correlation is evaluated [rad]


def directions_and_energies(g: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) compression directions and (n,) breakage energies [J] of one agglomerate's runs."""
    return g[["direction_x", "direction_y", "direction_z"]].to_numpy(), g.breakage_energy.to_numpy()


def energy_mark_test(d: np.ndarray, e: np.ndarray, permutations: int) -> dict:
    """The permutation test of the breakage energy's mark correlation (the page's seed)."""
    return mark_permutation_test(d, e, ANGLES, np.random.default_rng(SEED), n_permutations=permutations)


MARKS = ("breakage_energy", "energy_at_peak", "breakage_force", "deformation_at_breakage", "deformation_at_peak")


def other_marks_section(g: pd.DataFrame, d: np.ndarray, r: np.ndarray, permutations: int,
                        energy_test: dict) -> list[str]:
    """The permutation test of the mark correlation at small angles for every characteristic
    of the anisotropy runs, not just the paper's breakage energy, whose test (same seed and
    shuffles) is passed in (Bonferroni: with k marks tested, p < 0.05 / k for each)."""
    rows = []
    for c in MARKS:
        if c not in g or g[c].isna().any() or g[c].nunique() < 2:  # constant marks: undefined
            continue
        m = g[c].to_numpy()
        test = energy_test if c == "breakage_energy" else mark_permutation_test(
            d, m, r, np.random.default_rng(SEED), n_permutations=permutations)
        rows.append({"mark": c, "coefficient of variation": float(np.std(m, ddof=1) / np.mean(m)),
                     "mean theta, small angles": test["statistic"], "permutation p": test["p_value"]})
    if not rows:
        return []
    return ["Every characteristic as the mark (the same directions, bandwidth and shuffles; with "
            f"{len(rows)} marks tested, p < {ALPHA / len(rows):.3g} keeps the family at {ALPHA:g}):", "",
            table_markdown(pd.DataFrame(rows), ".3g"), ""]


def figure_mark(r: np.ndarray, test: dict, path: Path) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.8), dpi=150)
    ax.fill_between(r, test["envelope_low"], test["envelope_high"], color="0.85",
                    label="95 % envelope, shuffled energies")
    ax.plot(r, test["theta"], "-", color="tab:blue", label=r"$\hat\theta(r)$, our runs")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.axvline(test["small_angle"], color="tab:red", lw=0.8, ls="--", label="small-angle limit")
    ax.set_xlabel("angle r [rad]")
    ax.set_ylabel("mark correlation")
    ax.set_xlim(0, math.pi / 2)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_png(fig, path)
