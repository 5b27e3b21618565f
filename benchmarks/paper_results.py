"""docs/results.md: the paper's findings beside ours (issue 7).

    .venv/bin/python benchmarks/paper_results.py --study runs/table2 --study runs/homogeneous \
        --study runs/anisotropy --study runs/radius --notes docs/results_notes.md --out docs/results.md

``--study`` (repeatable): a study folder of ``coreshell study run``; which of the paper's
studies it is comes from its study.json (``table2``, ``homogeneous``, ``anisotropy``,
``radius``). The finished runs of each are written to ``docs/results/<name>.csv``
(committed, one row per run); without ``--study`` the page is rebuilt from those tables, so
it can grow over several sessions as the resumable studies grow.

``--variant NAME=FOLDER`` (repeatable): a paper study run again with some settings changed
(``--set``, usually on a ``--select``-ed part of it); its table goes to
``docs/results/variants/NAME.csv`` and the page compares it run by run (same agglomerate,
same direction) with its base study: ratios per value and the relative slopes of the
trends, with paired bootstrap intervals.

Every statement is a test on our runs with its sample size: Spearman's rank correlation of
the agglomerate means with the mixing ratio, Welch's t-test between groups of agglomerate
means, a quadratic fit for where a characteristic peaks, a permutation test for the mark
correlation at small angles, bootstrap intervals for Table 3. SI units (the figures show
mJ and %).
"""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from damage_location import MIXING_X as SLOPE_X
from damage_location import summary as damage_summary
from wrapper.campaign.runner import load_study
from wrapper.campaign.study import Study
from wrapper.campaign.table import fill_peak_characteristics, study_table
from wrapper.fileio import write_text_atomic
from wrapper.plotting import pyplot, save_png
from wrapper.statistics import agglomerate_means, mark_permutation_test, paired_ratio, relative_energy_statistics
from wrapper.statistics import figures
from wrapper.statistics.summary import table_markdown

STUDIES = ("table2", "homogeneous", "anisotropy", "radius")
CHARS = ("breakage_energy", "breakage_force", "deformation_at_breakage")
KEEP = ["run_id", "study", "agglomerate", "agglomerate_seed", "radius", "mixing", "core_mixing",
        "shell_mixing", "core_radius", "direction_index", "direction_x", "direction_y", "direction_z",
        "status", "broken", *CHARS, "deformation_at_peak", "energy_at_peak", "n_fragments",
        "largest_fragment_fraction", "peak_force", "steps", "stopped_early", "wall_time", "error"]
PAPER_TABLE3 = pd.DataFrame({"radius": [3e-3, 4e-3, 5e-3], "minimum": [0.253, 0.227, 0.123],
                             "maximum": [2.054, 2.524, 2.372], "variance": [0.327, 0.277, 0.201]})
ALPHA = 0.05
SEED = 20261214  # permutation test and bootstrap
VARIANTS = "variants"  # subfolder of the tables: the same study with some settings changed


# ------------------------------------------------------------------ tables
def collect(folders: list[Path], tables: Path) -> None:
    """Write docs/results/<study>.csv (and its settings) from study folders."""
    for folder in folders:
        write_table(folder, tables, None)


def write_table(folder: Path, out: Path, name: str | None) -> None:
    """The finished and failed runs of a study folder as ``out/<name>.csv`` (name: the
    study's own unless given), its settings and planned size as ``out/<name>.json``."""
    study = load_study(folder)
    if study.name not in STUDIES:
        raise SystemExit(f"{folder}: study {study.name!r} is not one of {', '.join(STUDIES)}")
    name = name or study.name
    table = study_table(study, folder)
    table = table[table.status.isin(["ok", "failed"])].copy()
    fill_peak_characteristics(table, study, folder)
    table = table[[c for c in KEEP if c in table]]
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f".{name}.csv.tmp"
    table.to_csv(tmp, index=False)
    tmp.replace(out / f"{name}.csv")
    info = {"study": study.to_dict(), "planned_runs": len(study.run_plan())}
    write_text_atomic(out / f"{name}.json", json.dumps(info, indent=1, sort_keys=True) + "\n")


def collect_variant(name: str, folder: Path, tables: Path) -> None:
    """Write docs/results/variants/<name>.csv (and .json) from the folder of a paper study
    run with changed settings (``coreshell study run table2 --set ... --select ...``)."""
    if not re.fullmatch(r"[a-z0-9_-]+", name):
        raise SystemExit(f"--variant {name!r}: the name must be lower-case letters, digits, '-' or '_'")
    write_table(folder, tables / VARIANTS, name)


def load_variants(tables: Path) -> dict[str, tuple[pd.DataFrame, dict]]:
    out = {}
    for path in sorted((tables / VARIANTS).glob("*.csv")):
        frame = pd.read_csv(path)
        frame["broken"] = frame.broken.astype(bool)
        out[path.stem] = (frame, json.loads(path.with_suffix(".json").read_text(encoding="utf-8")))
    return out


def load(tables: Path) -> dict[str, pd.DataFrame]:
    out = {}
    for name in STUDIES:
        path = tables / f"{name}.csv"
        if path.exists():
            frame = pd.read_csv(path)
            frame["broken"] = frame.broken.astype(bool)
            out[name] = frame
    return out


def means_of(runs: pd.DataFrame) -> pd.DataFrame:
    ok = runs[runs.status == "ok"]
    return agglomerate_means(ok, keep=["radius", "mixing", "core_mixing"])


def per_value(means: pd.DataFrame, runs: pd.DataFrame, x: str) -> pd.DataFrame:
    """Per value of x: agglomerates, runs, broken runs, mean and standard error of the
    agglomerate means (the standard error over agglomerates, NaN with one agglomerate) and
    the standard error over the runs (``_se_runs``: the scatter over directions alone)."""
    ok = runs[runs.status == "ok"]
    rows = []
    for value, g in means.groupby(x):
        r = ok[np.isclose(ok[x], value)]
        row = {x: value, "agglomerates": len(g), "runs": len(r), "broken": int(r.broken.sum())}
        for c in CHARS:
            v = g[c].dropna()
            row[c] = v.mean()
            row[f"{c}_se"] = v.std(ddof=1) / math.sqrt(len(v)) if len(v) > 1 else float("nan")
            w = r.loc[r.broken, c].dropna()  # over the runs: direction scatter only
            row[f"{c}_se_runs"] = w.std(ddof=1) / math.sqrt(len(w)) if len(w) > 1 else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ tests
def trend(means: pd.DataFrame, x: str, c: str) -> dict:
    g = means[[x, c]].dropna()
    varies = len(g) > 2 and g[x].nunique() > 1 and g[c].nunique() > 1  # else rho is undefined
    rho, p = stats.spearmanr(g[x], g[c]) if varies else (float("nan"), float("nan"))
    return {"rho": float(rho), "p": float(p), "n": len(g)}


def verdict_trend(t: dict, sign: int) -> str:
    if not np.isfinite(t["p"]):
        return "too few agglomerates"
    if t["p"] < ALPHA:
        return "reproduced" if np.sign(t["rho"]) == sign else "opposite trend"
    return "not resolved at this sample size"


def welch(a: pd.Series, b: pd.Series) -> dict:
    a, b = a.dropna(), b.dropna()
    if len(a) < 2 or len(b) < 2:
        return {"ratio": float(a.mean() / b.mean()) if len(a) and len(b) else float("nan"),
                "p": float("nan"), "n_a": len(a), "n_b": len(b)}
    t = stats.ttest_ind(a, b, equal_var=False)
    return {"ratio": float(a.mean() / b.mean()), "p": float(t.pvalue), "n_a": len(a), "n_b": len(b)}


def quadratic_peak(means: pd.DataFrame, x: str, c: str) -> dict:
    """Vertex of a least-squares parabola through the agglomerate means, with the sign of
    its curvature (negative: a maximum) and the curvature's standard error."""
    g = means[[x, c]].dropna()
    if g[x].nunique() < 3:
        return {"vertex": float("nan"), "curvature": float("nan"), "curvature_se": float("nan"), "n": len(g)}
    coef, cov = np.polyfit(g[x], g[c], 2, cov=True) if len(g) > 3 else (np.polyfit(g[x], g[c], 2), None)
    se = float(np.sqrt(cov[0, 0])) if cov is not None else float("nan")
    return {"vertex": float(-coef[1] / (2 * coef[0])), "curvature": float(coef[0]), "curvature_se": se,
            "n": len(g)}


def bootstrap_table3(runs: pd.DataFrame, rng: np.random.Generator, n: int = 2000) -> pd.DataFrame:
    """Table 3 with 95 % bootstrap intervals of the variance (runs resampled per agglomerate)."""
    ok = runs[(runs.status == "ok") & runs.broken]
    table = relative_energy_statistics(ok, group="radius")
    lows, highs = [], []
    for radius in table.radius:
        sub = ok[np.isclose(ok.radius, radius)]
        groups = [g.breakage_energy.to_numpy() for _, g in sub.groupby("agglomerate")]
        var = []
        for _ in range(n):
            rel = []
            for e in groups:
                s = rng.choice(e, size=len(e), replace=True)
                rel.append(s / s.mean())
            rel = np.concatenate(rel)
            var.append(np.var(rel, ddof=1) if len(rel) > 1 else np.nan)
        lows.append(np.nanpercentile(var, 2.5))
        highs.append(np.nanpercentile(var, 97.5))
    table["variance_low"], table["variance_high"] = lows, highs
    return table


def setting_changes(base: dict, variant: dict) -> dict[str, tuple]:
    """``section.key -> (base value, variant value)`` where two studies' simulation settings differ."""
    changes = {}
    for section in sorted(set(base) | set(variant)):
        b, v = base.get(section, {}), variant.get(section, {})
        for key in sorted(set(b) | set(v)):
            if b.get(key) != v.get(key):
                changes[f"{section}.{key}"] = (b.get(key), v.get(key))
    return changes


def paired_runs(base: pd.DataFrame, variant: pd.DataFrame) -> pd.DataFrame:
    """The runs of the variant and of its base study on the same agglomerate and direction,
    both finished and broken; columns ``<c>_base`` and ``<c>_variant``."""
    keep = ["agglomerate", "direction_index", "radius", "mixing", "core_mixing", *CHARS]
    b = base[(base.status == "ok") & base.broken][keep]
    v = variant[(variant.status == "ok") & variant.broken][["agglomerate", "direction_index", *CHARS]]
    return b.merge(v, on=["agglomerate", "direction_index"], suffixes=("_base", "_variant"))


def paired_ratios(pairs: pd.DataFrame, x: str) -> pd.DataFrame:
    """Per value of x: pairs, and for each characteristic the ratio of the variant's mean to
    the base's mean with its standard error (``paired_ratio``)."""
    rows = []
    for value, g in pairs.groupby(x):
        row = {x: value, "pairs": len(g)}
        for c in CHARS:
            p = paired_ratio(g[f"{c}_base"].to_numpy(), g[f"{c}_variant"].to_numpy())
            row[f"{c}_ratio"], row[f"{c}_se"] = p["ratio"], p["se"]
        rows.append(row)
    return pd.DataFrame(rows)


def relative_slopes(pairs: pd.DataFrame, x: str, c: str, rng: np.random.Generator, n: int = 2000) -> dict:
    """Least-squares slope of the agglomerate means of c against x, divided by the mean of
    those means [1/unit of x], for the base runs and the variant runs of the same pairs,
    and their difference; 95 % bootstrap intervals resample the directions of each
    agglomerate, the same draw for base and variant (so the difference is paired). A
    relative slope removes the change of scale a setting causes and keeps the trend."""
    groups = [(float(g[x].iloc[0]), g[f"{c}_base"].to_numpy(), g[f"{c}_variant"].to_numpy())
              for _, g in pairs.groupby("agglomerate")]
    xs = np.array([g[0] for g in groups])
    if len(np.unique(xs)) < 2:
        nan = float("nan")
        return {"base": nan, "variant": nan, "difference": nan, "low": {}, "high": {}, "n": len(groups)}

    def slopes(pick) -> tuple[float, float]:
        mb = np.array([b[i].mean() for (_, b, _), i in zip(groups, pick)])
        mv = np.array([v[i].mean() for (_, _, v), i in zip(groups, pick)])
        return np.polyfit(xs, mb, 1)[0] / mb.mean(), np.polyfit(xs, mv, 1)[0] / mv.mean()

    b0, v0 = slopes([np.arange(len(b)) for _, b, _ in groups])
    draws = np.array([slopes([rng.integers(0, len(b), len(b)) for _, b, _ in groups]) for _ in range(n)])
    draws = np.column_stack([draws, draws[:, 1] - draws[:, 0]])
    low, high = np.percentile(draws, 2.5, axis=0), np.percentile(draws, 97.5, axis=0)
    names = ("base", "variant", "difference")
    return {"base": float(b0), "variant": float(v0), "difference": float(v0 - b0),
            "low": dict(zip(names, map(float, low))), "high": dict(zip(names, map(float, high))),
            "n": len(groups)}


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


DAMAGE_COLUMNS = ["broken_share_to_peak", "radial_to_peak", "broken_share_to_breakage", "radial_to_breakage",
                  "axial_to_breakage", "fine_share_to_breakage", "breakage_energy"]


def damage_section(tables: Path) -> list[str]:
    """Where the bonds break, from ``damage.csv`` (``benchmarks/damage_location.py``)."""
    path = tables / "damage.csv"
    if not path.exists():
        return []
    table = pd.read_csv(path)
    lines = ["## Where the bonds break", "",
             "From `docs/results/damage.csv` (`benchmarks/damage_location.py`, one row per run): the share of "
             "the network broken up to the force peak and up to breakage, the mean distance of the broken "
             "bonds' midpoints from the centre (`radial`, over the agglomerate radius; 0.75 for bonds spread "
             "uniformly) and from the equatorial plane (`axial`, 0.5 uniform; the platens are at 1), and the "
             "share of the broken bonds that touch a small sphere. Means per mixing ratio.", ""]
    for name, s in damage_summary(table).items():
        g = table[table.study == name]
        means = g.groupby("mixing_ratio")[DAMAGE_COLUMNS].mean().reset_index()
        e, m = s["energy_vs_broken_bonds"], s["broken_bonds_vs_mixing"]
        lines += [f"`{name}` ({s['runs']} runs): Spearman rho of the breakage energy with the number of bonds "
                  f"broken up to breakage {e['rho']:.2f} (p = {fmt(e['p'])}); of that number with the mixing ratio "
                  f"{m['rho']:.2f} (p = {fmt(m['p'])}).", "",
                  table_markdown(means, ".3g", {"mixing_ratio": "g"}), ""]
    return lines


def moment_section(data: dict[str, pd.DataFrame]) -> list[str]:
    """Trends of the characteristics at breakage (the paper's moment: the fragments meet
    the criterion) and at the force peak before it, for the mixing-ratio studies."""
    rows, shares = [], []
    for name, x in SLOPE_X.items():
        runs = data.get(name)
        if runs is None or "energy_at_peak" not in runs:
            continue
        ok = runs[(runs.status == "ok") & runs.broken].dropna(subset=["energy_at_peak"])
        cols = ["breakage_energy", "energy_at_peak", "deformation_at_breakage", "deformation_at_peak"]
        means = ok.groupby("agglomerate")[[x, *cols]].mean()
        post = 1.0 - ok.energy_at_peak / ok.breakage_energy
        shares.append(f"{name} {post.mean():.2f} (range {post.min():.2f}-{post.max():.2f}, {len(ok)} runs)")
        for c in cols:
            t = trend(means, x, c)
            rows.append({"study": name, "characteristic": c, "mean": means[c].mean(),
                         "Spearman rho against the mixing ratio": t["rho"], "p": t["p"], "agglomerates": t["n"]})
    if not rows:
        return []
    return ["## The moment of breakage: at the fragments or at the force peak", "",
            "The paper's breakage is the first sample where two fragments of >= 4 spheres exist and the "
            "largest holds <= 90 % of the volume; `*_at_peak` are taken at the largest force before it "
            "instead. Share of the breakage energy done after the peak (how far apart the two moments "
            f"are): {'; '.join(shares)}.", "",
            table_markdown(pd.DataFrame(rows), ".3g", {"agglomerates": ".0f"}), ""]


def variant_section(name: str, runs: pd.DataFrame, info: dict, data: dict[str, pd.DataFrame],
                    infos: dict[str, dict], rng: np.random.Generator, resamples: int) -> list[str]:
    """Markdown for one variant: what changed, the paired ratios per value and the trends."""
    base_name = info["study"]["name"]
    if base_name not in data:
        return [f"### Variant `{name}`", "", f"Its base study {base_name} has no table yet.", ""]
    changes = setting_changes(infos[base_name]["study"]["simulation"], info["study"]["simulation"])
    changed = ", ".join(f"`{k}` {_value(b)} -> {_value(v)}" for k, (b, v) in changes.items()) or "nothing"
    pairs = paired_runs(data[base_name], runs)
    x = SLOPE_X.get(base_name, "radius")
    lines = [f"### Variant `{name}` of `{base_name}`", "",
             f"Changed: {changed}. {len(pairs)} runs paired with the base study's runs of the same agglomerate "
             "and direction (both broken). Ratio: variant mean / base mean, with its standard error.", ""]
    if pairs.empty:
        return lines + ["No pairs yet.", ""]
    ratios = paired_ratios(pairs, x)
    lines += [table_markdown(ratios, ".3g", {x: "g", "pairs": ".0f"}), ""]
    if base_name in SLOPE_X:
        rows = []
        for c in CHARS:
            s = relative_slopes(pairs, x, c, rng, resamples)
            rows.append({"characteristic": c, "base": _interval(s, "base"), "variant": _interval(s, "variant"),
                         "variant - base": _interval(s, "difference"), "agglomerates": s["n"]})
        lines += [f"Relative slope against {x} (slope of the agglomerate means / their mean, per unit of {x}; "
                  f"95 % paired bootstrap interval, {resamples} resamples):", "",
                  table_markdown(pd.DataFrame(rows)), ""]
    return lines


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


# ------------------------------------------------------------------ figures
def figure_overlay(cs: pd.DataFrame, homo: pd.DataFrame, path: Path) -> Path:
    """Per-value means (+- 1 SE) of core-shell (x = m_C) and homogeneous (x = m) agglomerates.

    The error bar is the standard error over agglomerates where a value has two or more,
    else the standard error over the runs of its one agglomerate."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), dpi=150)
    for ax, (c, label, scale) in zip(axes, figures.PANELS):
        for table, x, name, color in ((cs, "core_mixing", "core-shell, x = $m_C$", "tab:blue"),
                                      (homo, "mixing", "homogeneous, x = $m$", "tab:orange")):
            if table is None or table.empty:
                continue
            se = table[f"{c}_se"].fillna(table[f"{c}_se_runs"]).fillna(0.0)
            ax.errorbar(table[x], table[c] * scale, yerr=se * scale, fmt="o-",
                        ms=4, capsize=3, color=color, label=name)
        ax.set_xlabel("mixing ratio x")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Mean per mixing ratio (error bars: 1 standard error over agglomerates, or over the runs "
                 "where there is one agglomerate)", fontsize=9)
    fig.tight_layout()
    return save_png(fig, path)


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


# ------------------------------------------------------------------ page
def fmt(v: float, f: str = ".3g") -> str:
    return "n/a" if v is None or not np.isfinite(v) else format(v, f)


def build(tables: Path, out: Path, notes: Path | None, *, permutations: int = 999, resamples: int = 2000) -> None:
    data = load(tables)
    images = out.parent / "images"
    images.mkdir(parents=True, exist_ok=True)
    findings: list[dict] = []
    sections = [HEADER]
    if notes is not None:
        sections.append(notes.read_text(encoding="utf-8"))
    detail: list[str] = []

    infos = {name: json.loads((tables / f"{name}.json").read_text(encoding="utf-8")) for name in data}
    sample = []
    for name, runs in data.items():
        info = infos[name]
        ok = runs[runs.status == "ok"]
        comp = info["study"]["simulation"]["compression"]
        sample.append({"study": name, "planned (full study)": _full_size(name), "in this table": info["planned_runs"],
                       "finished": len(ok), "failed": int((runs.status == "failed").sum()),
                       "broken": int(ok.broken.sum()), "agglomerates": ok.agglomerate.nunique(),
                       "speed_m_per_s": comp["speed"], "timestep_factor": comp["timestep_factor"]})
    if sample:
        sections += ["## Sample sizes", "", table_markdown(pd.DataFrame(sample), ".3g"), ""]

    cs_means = means_of(data["table2"]) if "table2" in data else None
    homo_means = means_of(data["homogeneous"]) if "homogeneous" in data else None
    cs_values = per_value(cs_means, data["table2"], "core_mixing") if cs_means is not None else None
    homo_values = per_value(homo_means, data["homogeneous"], "mixing") if homo_means is not None else None

    if cs_means is not None:
        figures.figure5(cs_means, images / "results_figure5.png")
        t_e = trend(cs_means, "core_mixing", "breakage_energy")
        findings.append({"finding": "breakage energy rises with m_C",
                         "our result": f"Spearman rho = {fmt(t_e['rho'])}, p = {fmt(t_e['p'])}",
                         "n": f"{t_e['n']} agglomerates", "verdict": verdict_trend(t_e, +1)})
        ends = cs_means[np.isclose(cs_means.core_mixing, 0.0) | np.isclose(cs_means.core_mixing, 1.0)]
        middle = cs_means[(cs_means.core_mixing > 0.35) & (cs_means.core_mixing < 0.65)]
        w = welch(ends.breakage_force, middle.breakage_force)
        q = quadratic_peak(cs_means, "core_mixing", "breakage_force")
        findings.append({"finding": "breakage force higher for m_C near 0 or 1",
                         "our result": f"force at m_C in {{0, 1}} / m_C in {{0.4, 0.5, 0.6}} = {fmt(w['ratio'])} "
                                       f"(Welch p = {fmt(w['p'])}); parabola curvature {fmt(q['curvature'])} "
                                       f"+- {fmt(q['curvature_se'])} N",
                         "n": f"{w['n_a']} vs {w['n_b']} agglomerates",
                         "verdict": ("reproduced" if w["ratio"] > 1 and w["p"] < ALPHA else
                                     "opposite" if w["ratio"] < 1 and w["p"] < ALPHA else
                                     "not resolved at this sample size")})
        t_d = trend(cs_means, "core_mixing", "deformation_at_breakage")
        findings.append({"finding": "deformation at breakage rises with m_C",
                         "our result": f"Spearman rho = {fmt(t_d['rho'])}, p = {fmt(t_d['p'])}",
                         "n": f"{t_d['n']} agglomerates", "verdict": verdict_trend(t_d, +1)})
        detail += ["## Core-shell agglomerates against m_C (the paper's Figure 5)", "",
                   "Each point: the mean over the directions of one agglomerate.", "",
                   "![Figure 5](images/results_figure5.png)", "",
                   table_markdown(cs_values, ".4g", {"core_mixing": "g"}), ""]
    if homo_means is not None:
        figures.figure6(homo_means, images / "results_figure6.png", core_shell=cs_means)
        q = quadratic_peak(homo_means, "mixing", "deformation_at_breakage")
        top = homo_values.loc[homo_values.deformation_at_breakage.idxmax(), "mixing"] if len(homo_values) else np.nan
        findings.append({"finding": "homogeneous: deformation at breakage peaks near m = 0.6",
                         "our result": f"largest mean at m = {fmt(top, 'g')}; parabola vertex {fmt(q['vertex'], '.2f')} "
                                       f"(curvature {fmt(q['curvature'])} +- {fmt(q['curvature_se'])})",
                         "n": f"{q['n']} agglomerates",
                         "verdict": ("reproduced" if q["curvature"] < 0 and abs(q["vertex"] - 0.6) <= 0.15
                                     and q["curvature"] + 2 * q["curvature_se"] < 0 else
                                     "not resolved at this sample size")})
        t_h = trend(homo_means, "mixing", "breakage_energy")
        findings.append({"finding": "homogeneous: breakage energy rises with m (the paper's [14])",
                         "our result": f"Spearman rho = {fmt(t_h['rho'])}, p = {fmt(t_h['p'])}",
                         "n": f"{t_h['n']} agglomerates", "verdict": verdict_trend(t_h, +1)})
        if cs_values is not None:
            sim = curve_similarity(cs_values, homo_values)
            findings.append({"finding": "energy against m_C (core-shell) like energy against m (homogeneous)",
                             "our result": f"Pearson r of the per-value mean energies = {fmt(sim['r'])}, "
                                           f"p = {fmt(sim['p'])}",
                             "n": f"{sim['n']} values of the mixing ratio",
                             "verdict": ("reproduced" if sim["p"] < ALPHA and sim["r"] > 0 else
                                         "opposite" if sim["p"] < ALPHA and sim["r"] < 0 else
                                         "not resolved at this sample size")})
        detail += ["## Homogeneous agglomerates against m (the paper's Figure 6)", "",
                   "Blue: homogeneous agglomerates against m; orange: core-shell agglomerate means at m = m_C.", "",
                   "![Figure 6](images/results_figure6.png)", "",
                   table_markdown(homo_values, ".4g", {"mixing": "g"}), ""]
    if cs_means is not None and homo_means is not None:
        figure_overlay(cs_values, homo_values, images / "results_overlay.png")
        a = cs_means[np.isclose(cs_means.core_mixing, 0.5)]
        b = homo_means[np.isclose(homo_means.mixing, 0.5)]
        parts, ps = [], []
        for c in CHARS:
            w = welch(a[c], b[c])
            parts.append(f"{c.replace('_', ' ')} ratio {fmt(w['ratio'])} (p = {fmt(w['p'])})")
            ps.append(w["p"])
        findings.append({"finding": "m_C = 0.5 matches the homogeneous m = 0.5",
                         "our result": "; ".join(parts),
                         "n": f"{len(a)} vs {len(b)} agglomerates",
                         "verdict": ("consistent (no significant difference)" if np.all(np.array(ps) >= ALPHA)
                                     else "differs" if np.all(np.isfinite(ps)) else "too few agglomerates")})
        detail += ["## Core-shell and homogeneous means side by side", "",
                   "![overlay](images/results_overlay.png)", ""]

    if "anisotropy" in data:
        runs = data["anisotropy"]
        ok = runs[(runs.status == "ok") & runs.broken]
        for agg, g in ok.groupby("agglomerate"):
            d = g[["direction_x", "direction_y", "direction_z"]].to_numpy()
            e = g.breakage_energy.to_numpy()
            figures.figure7(d, e, images / "results_figure7.png")
            if len(g) >= 10:
                r = np.linspace(0.0, math.pi / 2, 60)
                test = mark_permutation_test(d, e, r, np.random.default_rng(SEED), n_permutations=permutations)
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

    detail += moment_section(data)
    detail += damage_section(tables)
    variants = load_variants(tables)
    if variants:
        detail += ["## Sensitivity to settings the paper leaves open", "",
                   "The same agglomerates and directions as a paper study, run again with some settings "
                   "changed (`coreshell study run <study> --set ... --select ...`).", ""]
        for name, (runs, info) in variants.items():
            detail += variant_section(name, runs, info, data, infos, np.random.default_rng(SEED), resamples)

    if findings:
        sections += ["## The paper's findings and ours", "",
                     f"Tests at the {int(ALPHA * 100)} % level on our runs; 'not resolved' means the sample "
                     "does not decide either way.", "", table_markdown(pd.DataFrame(findings)), ""]
    sections += detail
    write_text_atomic(out, "\n".join(sections) + "\n")
    print(out)


def _interval(s: dict, key: str) -> str:
    return f"{fmt(s[key])} [{fmt(s['low'].get(key))}, {fmt(s['high'].get(key))}]"


def _value(v) -> str:
    return format(v, "g") if isinstance(v, float) else repr(v)


def curve_similarity(cs: pd.DataFrame, homo: pd.DataFrame) -> dict:
    """Pearson correlation of the mean energies per value: core-shell at m_C, homogeneous at m."""
    m = cs.merge(homo, left_on="core_mixing", right_on="mixing", suffixes=("_cs", "_h"))
    if len(m) < 3:
        return {"r": float("nan"), "p": float("nan"), "n": len(m)}
    r, p = stats.pearsonr(m.breakage_energy_cs, m.breakage_energy_h)
    return {"r": float(r), "p": float(p), "n": len(m)}


def _full_size(name: str) -> int:
    return len(Study.from_toml(name).run_plan())


HEADER = """# Results: the paper's findings reproduced?

Generated by `benchmarks/paper_results.py` from the run tables in `docs/results/` (one row
per compression; the bulky run folders are not committed). The studies are the shipped
`table2`, `homogeneous`, `anisotropy` and `radius` studies, run resumably and scaled down
(`--agglomerates`, `--directions`: nested subsets, the same runs as the full studies) as
far as this machine allowed so far. SI units in the tables (J, N, -); the figures use mJ
and %.
"""


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--study", type=Path, action="append", default=[], help="a study folder (repeatable)")
    p.add_argument("--variant", action="append", default=[], metavar="NAME=FOLDER",
                   help="a paper study run with changed settings, compared run by run with its base (repeatable)")
    p.add_argument("--tables", type=Path, default=Path("docs/results"))
    p.add_argument("--notes", type=Path, help="Markdown discussion to put after the header")
    p.add_argument("--out", type=Path, default=Path("docs/results.md"))
    args = p.parse_args()
    if args.study:
        collect(args.study, args.tables)
    for item in args.variant:
        name, sep, folder = item.partition("=")
        if not sep:
            raise SystemExit(f"--variant {item!r}: expected NAME=FOLDER")
        collect_variant(name, Path(folder), args.tables)
    build(args.tables, args.out, args.notes)


if __name__ == "__main__":
    main()
