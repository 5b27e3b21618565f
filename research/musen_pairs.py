"""MUSEN itself against our runs of the same agglomerates and directions, run by run.

    .venv/bin/python research/musen_pairs.py --musen STUDY_FOLDER --ours docs/results/radius.csv \
        [--resamples 2000] [--json OUT.json]

``--musen``: a study run with ``engine = "musen"`` (or ``--musen-table`` its run table, the
CSV kept in ``docs/results/variants/radius_cmusen.csv``) (CMUSEN; ``coreshell study run radius
--set compression.engine=musen --set compression.early_stop=false ...``); ``--ours``: the
run table of the same study run in LAMMPS (a ``docs/results/<study>.csv``). Runs are paired
by agglomerate seed, radius and direction index (the same agglomerate, direction, time
step and platen speed). Prints Markdown: per characteristic the pairs, the mean of the
ratios ours / MUSEN with a 95 % bootstrap interval (pairs resampled), the ratio of the
means over the same pairs, the smallest and largest ratio; and how often the two agree on
whether the run broke by the paper's criterion. SI units in the tables.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))

from results_tables import SEED  # noqa: E402
from wrapper.campaign.runner import load_study  # noqa: E402
from wrapper.campaign.table import fill_peak_characteristics, study_table  # noqa: E402
from wrapper.statistics.summary import table_markdown  # noqa: E402

KEY = ["agglomerate_seed", "radius", "direction_index"]
#: characteristic -> the runs it is defined for ("all": every finished run; "broken": both broken)
CHARACTERISTICS = {"peak_force": "all", "breakage_force": "broken", "breakage_energy": "broken",
                   "deformation_at_breakage": "broken", "energy_at_peak": "broken", "deformation_at_peak": "broken"}


def musen_table(folder: Path) -> pd.DataFrame:
    study = load_study(folder)
    if study.simulation.compression.engine != "musen":
        raise SystemExit(f"{folder}: not a study run with engine = 'musen'")
    table = study_table(study, folder)
    fill_peak_characteristics(table, study, folder)
    return table[table.status == "ok"]


def our_table(folder: Path) -> pd.DataFrame:
    study = load_study(folder)
    table = study_table(study, folder)
    fill_peak_characteristics(table, study, folder)
    return table


def paired(musen: pd.DataFrame, ours: pd.DataFrame) -> pd.DataFrame:
    return musen.merge(ours[ours.status == "ok"], on=KEY, suffixes=("_musen", "_ours"))


def compare(pairs: pd.DataFrame, resamples: int, rng: np.random.Generator) -> tuple[pd.DataFrame, dict]:
    rows = []
    for c, which in CHARACTERISTICS.items():
        p = pairs
        if which == "broken":
            p = pairs[pairs.broken_musen.astype(bool) & pairs.broken_ours.astype(bool)]
        p = p[p[f"{c}_musen"].notna() & p[f"{c}_ours"].notna()]
        if p.empty:
            continue
        ours, theirs = p[f"{c}_ours"].to_numpy(float), p[f"{c}_musen"].to_numpy(float)
        ratio = ours / theirs
        boot = [ratio[rng.integers(0, len(ratio), len(ratio))].mean() for _ in range(resamples)]
        rows.append({"characteristic": c, "pairs": len(p), "mean ratio": ratio.mean(),
                     "low": float(np.percentile(boot, 2.5)), "high": float(np.percentile(boot, 97.5)),
                     "ratio of means": ours.mean() / theirs.mean(), "min": ratio.min(), "max": ratio.max()})
    agree = {"runs": len(pairs), "both broken": int((pairs.broken_musen & pairs.broken_ours).sum()),
             "only MUSEN broken": int((pairs.broken_musen & ~pairs.broken_ours).sum()),
             "only ours broken": int((~pairs.broken_musen & pairs.broken_ours).sum()),
             "neither": int((~pairs.broken_musen & ~pairs.broken_ours).sum())}
    return pd.DataFrame(rows), agree


def main() -> None:
    p = argparse.ArgumentParser()
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--musen", type=Path, help="a study folder run with engine = 'musen'")
    which.add_argument("--musen-table", type=Path,
                       help="its run table, as kept in docs/results/variants/radius_cmusen.csv")
    p.add_argument("--ours", type=Path, required=True, help="our run table (CSV) or study folder")
    p.add_argument("--resamples", type=int, default=2000)
    p.add_argument("--json", type=Path)
    args = p.parse_args()
    if args.musen is not None:
        musen = musen_table(args.musen)
    else:
        musen = pd.read_csv(args.musen_table)
        musen = musen[musen.status == "ok"]
    ours = pd.read_csv(args.ours) if args.ours.suffix == ".csv" else our_table(args.ours)
    for t in (musen, ours):
        t["broken"] = t["broken"].astype(bool)
    pairs = paired(musen, ours)
    lines = []
    result = {}
    for radius, group in [("all", pairs), *sorted(pairs.groupby("radius"))]:
        table, agree = compare(group, args.resamples, np.random.default_rng(SEED))
        label = "all radii" if radius == "all" else f"r = {radius * 1e3:g} mm"
        lines += [f"**{label}** ({agree['runs']} paired runs; broken in both {agree['both broken']}, only in "
                  f"MUSEN {agree['only MUSEN broken']}, only in ours {agree['only ours broken']}, in neither "
                  f"{agree['neither']}):", "", table_markdown(table, ".3f", {"pairs": ".0f"}), ""]
        result[str(radius)] = {"agreement": agree, "ratios": table.to_dict(orient="records")}
    print("\n".join(lines))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
