"""docs/results.md, the radius section: the spread of the relative breakage energy against
the agglomerate radius (the paper's Table 3), with bootstrap intervals."""

from __future__ import annotations

import numpy as np
import pandas as pd

from results_tables import PAPER_TABLE3, SEED, profile_label
from results_tests import bootstrap_table3
from wrapper.statistics.summary import table_markdown


def radius_section(data: dict[str, pd.DataFrame], resamples: int,
                   variants: dict[str, tuple[pd.DataFrame, dict]] | None = None) -> tuple[list[dict], list[str]]:
    """(findings, Markdown lines) of the radius study, if ``data`` has it; ``variants``
    (name -> (runs, info)) adds Table 3 of every variant of the study (e.g. the same runs
    in another compression profile)."""
    findings: list[dict] = []
    detail: list[str] = []
    if "radius" in data:
        runs = data["radius"]
        t3 = table3_beside_paper(runs, resamples)
        cols = ["radius_mm", "n_agglomerates", "n_runs", "minimum", "minimum_paper", "maximum", "maximum_paper",
                "variance", "variance_low", "variance_high", "variance_paper"]
        findings.append({"finding": "spread of relative energy shrinks from r = 3 to 5 mm (Table 3)",
                         "our result": "variance " + ", ".join(f"{x:.3f}" for x in t3.variance)
                                       + " (paper 0.327, 0.277, 0.201)",
                         "n": ", ".join(f"{int(n)}" for n in t3.n_runs) + " runs",
                         "verdict": table3_verdict(t3)})
        formats = {"radius_mm": "g", "n_agglomerates": ".0f", "n_runs": ".0f"}
        detail += ["## Relative breakage energy against the radius (the paper's Table 3)", "",
                   "Energy of each direction / mean of its agglomerate; variance with a 95 % bootstrap interval "
                   f"(directions resampled per agglomerate, {resamples} resamples, seed {SEED}).", "",
                   table_markdown(t3[cols], ".3f", formats), ""]
        if "energy_at_peak" in runs and runs.energy_at_peak.notna().any():
            peak = table3_beside_paper(runs.assign(breakage_energy=runs.energy_at_peak), resamples)
            detail += ["The same statistics of the energy at the force peak before breakage (`energy_at_peak`), "
                       f"verdict: {table3_verdict(peak)}:", "", table_markdown(peak[cols], ".3f", formats), ""]
        for name, (vruns, info) in sorted((variants or {}).items()):
            if info["study"]["name"] != "radius":
                continue
            if not ((vruns.status == "ok") & vruns.broken).any():
                continue
            vt3 = table3_beside_paper(vruns, resamples)
            detail += [f"The breakage energy in the variant `{name}` (profile `{profile_label(name, info)}`), verdict: "
                       f"{table3_verdict(vt3)}:", "", table_markdown(vt3[cols], ".3f", formats), ""]
    return findings, detail


def table3_beside_paper(runs: pd.DataFrame, resamples: int) -> pd.DataFrame:
    """``bootstrap_table3`` of the runs with the paper's values beside, ordered by radius."""
    t3 = bootstrap_table3(runs, np.random.default_rng(SEED), resamples)
    merged = t3.merge(PAPER_TABLE3, on="radius", how="left", suffixes=("", "_paper")).sort_values("radius")
    merged["radius_mm"] = merged.radius * 1e3
    return merged.reset_index(drop=True)


def table3_verdict(t3: pd.DataFrame) -> str:
    """'reproduced' where the variance falls with the radius and the 95 % intervals of the
    smallest and largest radius do not overlap; the size of our spread against the paper's
    where every paper variance lies outside our interval."""
    v = t3.variance.to_numpy()
    if len(v) < 2:
        return "too few radii"
    falls = bool(np.all(np.diff(v) < 0))
    if falls and t3.variance_low.iloc[0] > t3.variance_high.iloc[-1]:
        verdict = "reproduced"
    elif falls:
        verdict = "same ordering, not resolved at this sample size"
    else:
        verdict = "not reproduced at this sample size"
    paper = t3.variance_paper.to_numpy()
    if np.all(np.isfinite(paper)) and np.all(v > 0):
        if np.all(paper > t3.variance_high.to_numpy()):
            verdict += f"; our spread is {np.median(paper / v):.0f}x smaller than the paper's"
        elif np.all(paper < t3.variance_low.to_numpy()):
            verdict += f"; our spread is {np.median(v / paper):.0f}x larger than the paper's"
    return verdict
