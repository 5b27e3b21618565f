"""Our realisations of one radius against MUSEN's runs and against each other, from run tables:
is the difference of a characteristic resolved from realisation noise? (The 5 mm energy at
the force peak of docs/musen.md: (a) the peak taken over the same range on both sides, (b)
three realisations of the default model.)

    PYTHONPATH=.:research .venv/bin/python research/musen_realisation_pairs.py \
        --musen docs/results/variants/radius_cmusen.csv \
        --ours docs/results/radius.csv docs/results/variants/radius5_platen_gap.csv \
        docs/results/variants/radius5_timestep.csv --names R1 R2 R3 [--radius 0.005] [--per-run]

Pairing, filters and bootstrap are research/musen_pairs.py's (``paired``, ``compare``:
runs keyed by agglomerate seed, radius and direction; "broken" characteristics over the
pairs broken in both; mean of the ratios, 2000 resamples of the pairs, rng seed SEED).
Added per characteristic: the median ratio, the mean without the largest ratio, the
geometric mean, a Wilcoxon signed-rank test and a sign test on the log ratios.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent))
import musen_pairs as mp  # noqa: E402  (research/ on PYTHONPATH)
from results_tables import SEED  # noqa: E402

CHARS = ["peak_force", "breakage_force", "breakage_energy", "deformation_at_breakage", "energy_at_peak",
         "deformation_at_peak"]


def load(path: Path, radius: float) -> pd.DataFrame:
    t = pd.read_csv(path)
    t = t[(t.status == "ok") & np.isclose(t.radius, radius)].copy()
    t["broken"] = t["broken"].astype(bool)
    return t


def table(ref: pd.DataFrame, other: pd.DataFrame, label: str, resamples: int = 2000) -> str:
    """``other`` / ``ref`` (ref takes musen_pairs' "musen" side)."""
    pairs = mp.paired(ref, other)
    summary, agree = mp.compare(pairs, resamples, np.random.default_rng(SEED))
    lines = [f"**{label}** ({agree['runs']} pairs; broken in both {agree['both broken']}, only in the "
             f"reference {agree['only MUSEN broken']}, only in the other {agree['only ours broken']}, "
             f"neither {agree['neither']})", "",
             "| characteristic | n | mean ratio | 95 % interval | median | mean w/o max | geo. mean | "
             "Wilcoxon p | sign test (>1 of n) p | min | max |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    both = pairs[pairs.broken_musen & pairs.broken_ours]
    for row in summary.to_dict(orient="records"):
        c = row["characteristic"]
        p = pairs if mp.CHARACTERISTICS[c] == "all" else both
        p = p[p[f"{c}_musen"].notna() & p[f"{c}_ours"].notna()]
        r = (p[f"{c}_ours"] / p[f"{c}_musen"]).to_numpy(float)
        lr = np.log(r)
        w = stats.wilcoxon(lr).pvalue if np.any(lr != 0) else 1.0
        up = int((lr > 0).sum()); nz = int((lr != 0).sum())
        s = stats.binomtest(up, nz).pvalue if nz else 1.0
        lines.append(f"| {c} | {len(r)} | {row['mean ratio']:.3f} | {row['low']:.3f}-{row['high']:.3f} | "
                     f"{np.median(r):.3f} | {np.sort(r)[:-1].mean():.3f} | {np.exp(lr.mean()):.3f} | {w:.2g} | "
                     f"{up} of {nz}: {s:.2g} | {r.min():.3f} | {r.max():.3f} |")
    return "\n".join(lines) + "\n"


def definition_check(musen: pd.DataFrame, ours: pd.DataFrame) -> str:
    """(a): is each side's force peak inside the deformation range both curves cover and
    before both breakage points? (Then restricting the peak to the common range changes
    nothing.) And the global maximum (peak_force, over each curve's whole length: MUSEN
    to 35 %, ours to breakage + the early-stop margin) against the maximum up to breakage."""
    p = mp.paired(musen, ours)
    b = p[p.broken_musen & p.broken_ours]
    common = np.minimum(b.deformation_at_breakage_musen, b.deformation_at_breakage_ours)
    inside = (b.deformation_at_peak_musen <= common) & (b.deformation_at_peak_ours <= common)
    lines = [f"pairs broken in both: {len(b)}; both peaks before the earlier of the two breakage points: "
             f"{int(inside.sum())} (largest peak deformation {max(b.deformation_at_peak_musen.max(), b.deformation_at_peak_ours.max()):.4f}, "
             f"smallest breakage deformation {common.min():.4f})",
             f"global maximum above the maximum up to breakage: MUSEN {int((b.peak_force_musen > b.breakage_force_musen * (1 + 1e-12)).sum())}, "
             f"ours {int((b.peak_force_ours > b.breakage_force_ours * (1 + 1e-12)).sum())} of {len(b)}",
             f"our final deformation - deformation at breakage: {(b.final_deformation - b.deformation_at_breakage_ours).min():.4f}-"
             f"{(b.final_deformation - b.deformation_at_breakage_ours).max():.4f}" if "final_deformation" in b else ""]
    per = b[["direction_index", "deformation_at_peak_ours", "deformation_at_peak_musen", "breakage_force_ours",
             "breakage_force_musen", "energy_at_peak_ours", "energy_at_peak_musen", "deformation_at_breakage_ours",
             "deformation_at_breakage_musen"]].copy()
    per["energy_ratio"] = per.energy_at_peak_ours / per.energy_at_peak_musen
    per["def_ratio"] = per.deformation_at_peak_ours / per.deformation_at_peak_musen
    return "\n".join(lines) + "\n\n" + per.sort_values("energy_ratio").to_string(index=False, float_format="%.4f") + "\n"


def spread(musen: pd.DataFrame, ours: list[pd.DataFrame], names: list[str], c: str = "energy_at_peak") -> str:
    """Pairs broken in MUSEN and in every realisation: per realisation its mean ratio to
    MUSEN; the mean over the realisations of each pair against MUSEN (bootstrap as
    compare); the SD of the log ratios ours/ours and ours/MUSEN."""
    m = musen[mp.KEY + ["broken", c]].rename(columns={c: "musen", "broken": "b_musen"})
    for name, t in zip(names, ours):
        m = m.merge(t[mp.KEY + ["broken", c]].rename(columns={c: name, "broken": f"b_{name}"}), on=mp.KEY)
    m = m[m[[f"b_{n}" for n in ["musen", *names]]].all(axis=1)]
    x = m[names].to_numpy(float)
    y = m["musen"].to_numpy(float)
    mean_r = x.mean(axis=1) / y
    rng = np.random.default_rng(SEED)
    boot = [mean_r[rng.integers(0, len(mean_r), len(mean_r))].mean() for _ in range(2000)]
    lines = [f"**{c}, the {len(m)} pairs broken in MUSEN and in all {len(names)} realisations:**", ""]
    for i, n in enumerate(names):
        lines.append(f"- {n} / MUSEN: mean ratio {np.mean(x[:, i] / y):.3f}, median {np.median(x[:, i] / y):.3f}")
    lines.append(f"- mean of the realisations / MUSEN: mean ratio {mean_r.mean():.3f} "
                 f"({np.percentile(boot, 2.5):.3f}-{np.percentile(boot, 97.5):.3f}), median {np.median(mean_r):.3f}, "
                 f"Wilcoxon p {stats.wilcoxon(np.log(mean_r)).pvalue:.2g}, above 1: {int((mean_r > 1).sum())} of {len(m)}")
    lo = np.log(x)
    oo = [lo[:, i] - lo[:, j] for i in range(len(names)) for j in range(i + 1, len(names))]
    om = [lo[:, i] - np.log(y) for i in range(len(names))]
    lines.append(f"- SD of the log ratio over the pairs: ours/ours {np.mean([np.std(d, ddof=1) for d in oo]):.3f} "
                 f"(mean over the {len(oo)} couples), ours/MUSEN {np.mean([np.std(d, ddof=1) for d in om]):.3f}; "
                 f"per-pair SD of log {c} over our realisations (RMS) {np.sqrt(np.mean(np.var(lo, axis=1, ddof=1))):.3f}")
    return "\n".join(lines) + "\n"


def main() -> None:
    a = argparse.ArgumentParser()
    a.add_argument("--musen", type=Path, required=True)
    a.add_argument("--ours", type=Path, nargs="+", required=True, help="run tables, the first docs/results/radius.csv")
    a.add_argument("--names", nargs="+")
    a.add_argument("--radius", type=float, default=0.005)
    a.add_argument("--per-run", action="store_true")
    args = a.parse_args()
    names = args.names or [f"R{i + 1}" for i in range(len(args.ours))]
    musen = load(args.musen, args.radius)
    ours = [load(p, args.radius) for p in args.ours]
    out = [f"## r = {args.radius * 1e3:g} mm", "", "### (a) peak range", "", definition_check(musen, ours[0])]
    for n, t in zip(names, ours):
        out.append(table(musen, t, f"{n} / MUSEN"))
    for i in range(len(ours)):
        for j in range(i + 1, len(ours)):
            out.append(table(ours[i], ours[j], f"{names[j]} / {names[i]}"))
    if len(ours) > 1:
        for c in ("energy_at_peak", "deformation_at_peak", "breakage_energy"):
            out.append(spread(musen, ours, names, c))
    if args.per_run:
        d = musen[mp.KEY + ["broken", "deformation_at_peak", "energy_at_peak"]]
        for n, t in zip(names, ours):
            d = d.merge(t[mp.KEY + ["broken", "deformation_at_peak", "energy_at_peak", "breakage_force"]].add_suffix(
                f"_{n}").rename(columns={f"{k}_{n}": k for k in mp.KEY}), on=mp.KEY)
        out.append(d.drop(columns=["agglomerate_seed", "radius"]).to_string(index=False, float_format="%.4f"))
    print("\n".join(out))


if __name__ == "__main__":
    main()
