"""What the paper's 4,800 compressions cost on this machine, from complete runs.

The paper's studies (table2 2,200, homogeneous 2,200, anisotropy 100, radius 300 runs)
sweep m_C, m or r; the cost of a run grows with the agglomerate's bond count and with how
late it breaks (the early stop ends a run 0.5 % of deformation after breakage, and in the
default model breakage comes at 20-33 %). So this runs, for each study, complete runs of
its own agglomerates at the ends and the middle of its sweep (first agglomerate, first
direction, the study's settings: early stop, 35 %), two at a time as a campaign on the two
cores would, and projects: hours = sum over studies of runs x mean seconds per run / 2
workers. Prints JSON (seconds per run, the projection, the 10 h target of issue 31).

    .venv/bin/python benchmarks/bench_paper_campaign.py [--workers 2] [--profile default]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import tempfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import pandas as pd  # noqa: E402

from wrapper.campaign.runner import run_study  # noqa: E402
from wrapper.campaign.study import Study  # noqa: E402

#: study -> (runs in the paper's study, swept key, the values run here)
SAMPLES = {
    "table2": (2200, "core_mixing", [0.0, 0.5, 1.0]),
    "homogeneous": (2200, "mixing", [0.0, 0.5, 1.0]),
    "radius": (300, "radius", [3e-3, 4e-3, 5e-3]),
    # anisotropy: one m_C = 0.3 agglomerate of table2's kind, 100 directions
    "anisotropy": (100, None, None),
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--profile", default=None, help="compression profile (default: the studies' own)")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_paper."))
    try:
        per_study = {}
        for name, (count, key, values) in SAMPLES.items():
            study = Study.from_toml(name)
            overrides = {"compression.profile": args.profile} if args.profile else None
            study = study.scaled(agglomerates=1, directions=1, overrides=overrides,
                                 select={key: values} if key else None)
            counts = run_study(study, work / name, workers=args.workers, progress=False)
            table = pd.read_csv(work / name / "results.csv")
            ok = table[table["status"] == "ok"]
            rows = [{"value": None if key is None else float(r[key]), "wall_s": float(r["wall_time"]),
                     "steps": int(r["steps"]), "broken": bool(r["broken"]),
                     "deformation_at_breakage": None if pd.isna(r["deformation_at_breakage"])
                     else float(r["deformation_at_breakage"])} for _, r in ok.iterrows()]
            per_study[name] = {"runs_in_paper": count, "swept": key, "runs": rows, "failed": counts.get("failed", 0),
                               "mean_wall_s": statistics.mean(r["wall_s"] for r in rows) if rows else None}
        hours = sum(s["runs_in_paper"] * s["mean_wall_s"] for s in per_study.values()) / args.workers / 3600
        print(json.dumps({
            "benchmark": "paper_campaign",
            "workers": args.workers,
            "profile": args.profile or "the studies' own (default)",
            "studies": per_study,
            "projected_hours_for_4800_runs": hours,
            "target_hours": 10.0,  # issue 31 (24 h before the compiled contact law)
        }, indent=2))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
