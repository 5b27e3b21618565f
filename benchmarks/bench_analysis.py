"""Benchmark of the analysis stage (issue: one paper-sized run <= 0.2 s; mark
correlation of 100 directions on 200 distances <= 50 ms).

The run folder is synthetic but paper-sized: the paper's agglomerate (about 1,300 spheres,
6,000 bonds) rendered into agglomerate.data, 3,500 force samples (0.35 deformation at the
default sampling), and every bond breaking at a random time. Prints JSON.

    .venv/bin/python benchmarks/bench_analysis.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from wrapper import AgglomerateParameters, generate_agglomerate
from wrapper.analysis.run_analysis import analyze_run
from wrapper.run.lammps.deck import render_deck
from wrapper.statistics import directions, mark_correlation


def synthetic_run(folder: Path, n_samples: int = 3501) -> dict:
    agg = generate_agglomerate(AgglomerateParameters(core_mixing=0.7), 0)
    deck = render_deck(agg)
    folder.mkdir(parents=True)
    deck.write(folder)
    every, dt, height = deck.meta["sample_every"], deck.meta["timestep"], deck.meta["height"]
    step = np.arange(n_samples) * every
    t = step * dt
    disp = 0.1 * t
    force = 200.0 * np.sin(np.pi * disp / disp[-1]) + 5.0
    rng = np.random.default_rng(1)
    rows = [f"{s} {ti!r} {d!r} {d / height!r} {f!r} {f!r} 0" for s, ti, d, f in
            zip(step.tolist(), t.tolist(), disp.tolist(), force.tolist())]
    (folder / "force.txt").write_text("# header\n" + "\n".join(rows) + "\n")
    breaks = np.sort(rng.integers(1, step[-1], len(agg.bonds)))
    order = rng.permutation(len(agg.bonds))
    lines = [f"{s} {agg.bonds[k, 0] + 1} {agg.bonds[k, 1] + 1}" for s, k in zip(breaks.tolist(), order.tolist())]
    (folder / "broken_bonds.txt").write_text("\n".join(lines) + "\n")
    return {"spheres": agg.n_particles, "bonds": len(agg.bonds), "samples": n_samples}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_analysis."))
    try:
        info = synthetic_run(work / "run")
        analyze_run(work / "run", plot=False)  # warm-up; also writes the CSVs once
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            analyze_run(work / "run", plot=False)
            times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        analyze_run(work / "run", plot=True)
        with_plot = time.perf_counter() - t0

        d = directions(100)
        marks = np.random.default_rng(0).random(100)
        r = np.linspace(0, np.pi / 2, 200)
        mark_correlation(d, marks, r)
        mc = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            mark_correlation(d, marks, r)
            mc.append(time.perf_counter() - t0)
        print(json.dumps({
            "benchmark": "analysis",
            **info,
            "analyze_run_s_median": statistics.median(times),
            "analyze_run_target_s": 0.2,
            "analyze_run_with_png_s": with_plot,
            "mark_correlation_100_dirs_200_r_s_median": statistics.median(mc),
            "mark_correlation_target_s": 0.05,
            "repeats": args.repeats,
        }, indent=2))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
