"""Benchmark of the study runner with tiny runs (issue: 2 workers >= 1.8 x the throughput
of 1 on 2 cores; coordination cost per run <= 0.5 s).

A tiny study (about 150-sphere agglomerates, short compressions) is run with 1 and with 2
local workers, alternately, the agglomerates generated beforehand so that only runs are
timed. Coordination cost per run = (wall time with 1 worker - sum of the task processes'
own times, from start to exit) / runs: planning, submitting, collecting, writing the
table. ``task_process_s_per_run`` is the rest: the fresh process and the run itself.
Prints JSON.

    .venv/bin/python benchmarks/bench_campaign.py [--repeats 3] [--runs-per-agglomerate 6]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
import tomllib
from pathlib import Path

from wrapper.campaign.runner import run_study
from wrapper.campaign.study import Study

TINY = """
[study]
name = "bench"
seed = 3
agglomerates = 2
directions = {directions}

[agglomerate]
radius = 0.6e-3
r_large = 0.16e-3
r_small = 0.08e-3
core_mixing = 0.7

[compression]
speed = 2.0
max_deformation = 0.08
"""


def timed_run(study: Study, out: Path, agglomerates: Path, workers: int) -> tuple[float, float]:
    shutil.copytree(agglomerates, out / "agglomerates")
    t0 = time.perf_counter()
    counts = run_study(study, out, workers=workers, progress=False)
    wall = time.perf_counter() - t0
    assert counts["finished"] == counts["planned"], counts
    return wall, counts["process_time"]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--runs-per-agglomerate", type=int, default=6)
    args = parser.parse_args()
    study = Study.from_mapping(tomllib.loads(TINY.format(directions=args.runs_per_agglomerate)))
    n_runs = len(study.run_plan())
    work = Path(tempfile.mkdtemp(prefix="bench_campaign."))
    try:
        warm = work / "warm"
        run_study(study.scaled(directions=1), warm, workers=2, progress=False)
        one, two, overhead = [], [], []
        for k in range(args.repeats):
            w1, p1 = timed_run(study, work / f"one{k}", warm / "agglomerates", 1)
            w2, _ = timed_run(study, work / f"two{k}", warm / "agglomerates", 2)
            one.append(w1)
            two.append(w2)
            overhead.append((w1 - p1) / n_runs)
        print(json.dumps({
            "benchmark": "campaign",
            "runs": n_runs,
            "repeats": args.repeats,
            "wall_1_worker_s_median": statistics.median(one),
            "wall_2_workers_s_median": statistics.median(two),
            "throughput_ratio_2_vs_1": statistics.median(one) / statistics.median(two),
            "throughput_ratio_target": 1.8,
            "coordination_s_per_run_median": statistics.median(overhead),
            "coordination_target_s": 0.5,
            "task_process_s_per_run": (statistics.median(one) - statistics.median(overhead) * n_runs) / n_runs,
        }, indent=2))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
