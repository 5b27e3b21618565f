"""Convergence of the open simulation settings (issue 7): platen speed and time step.

Runs, resumably, the paper's agglomerate (r = 4 mm) for two core mixing ratios and a few
directions at several platen speeds (and time-step factors), one study folder per setting,
and writes a summary table (CSV and Markdown) of the breakage characteristics: mean and
spread over the runs of each setting, and the ratio to the slowest, most careful setting.

    .venv/bin/python benchmarks/convergence_study.py --out convergence --workers 2 \
        --speeds 1.0 0.5 0.2 0.1 --factors 0.2 --directions 2

Study folders are big (decks, curves); commit only the summary.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from wrapper.campaign.runner import run_study
from wrapper.campaign.study import Study
from wrapper.campaign.table import study_table
from wrapper.fileio import write_text_atomic
from wrapper.statistics.summary import table_markdown

CHARS = ("breakage_energy", "breakage_force", "deformation_at_breakage")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--out", default="convergence")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--speeds", type=float, nargs="+", default=[1.0, 0.5, 0.2, 0.1])
    p.add_argument("--factors", type=float, nargs="+", default=[0.2])
    p.add_argument("--core-mixing", type=float, nargs="+", default=[0.3, 0.7])
    p.add_argument("--directions", type=int, default=2)
    args = p.parse_args()
    out = Path(args.out)
    base = Study.from_toml("table2").scaled(agglomerates=1, directions=args.directions,
                                            select={"core_mixing": args.core_mixing})
    frames = []
    for factor in args.factors:
        for speed in args.speeds:
            study = base.scaled(overrides={"compression.speed": speed, "compression.timestep_factor": factor})
            folder = out / f"speed{speed:g}_dt{factor:g}"
            run_study(study, folder, workers=args.workers)
            table = study_table(study, folder)
            table["speed"], table["timestep_factor"] = speed, factor
            frames.append(table)
            summarize(pd.concat(frames), out)


def summarize(table: pd.DataFrame, out: Path) -> None:
    ok = table[(table.status == "ok") & table.broken.astype(bool)]
    rows = ok.groupby(["core_mixing", "speed", "timestep_factor"])[list(CHARS)].agg(["mean", "std", "count"])
    rows.columns = [f"{a}_{b}" for a, b in rows.columns]
    rows = rows.reset_index()
    for c in CHARS:
        ref = rows.sort_values(["speed", "timestep_factor"]).groupby("core_mixing")[f"{c}_mean"].transform("first")
        rows[f"{c}_vs_slowest"] = rows[f"{c}_mean"] / ref
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "runs.csv", index=False)
    rows.to_csv(out / "summary.csv", index=False)
    write_text_atomic(out / "summary.md", table_markdown(rows))


if __name__ == "__main__":
    main()
