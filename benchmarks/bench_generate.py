"""Benchmark of agglomerate generation (issue: both packing stages + bond network).

Prints JSON: for the paper's agglomerate (r = 4 mm, m_C = 0.7) the median wall time of
several generations on one core, and a table of time and sphere count for r = 3, 4, 5, 8 mm.

    .venv/bin/python benchmarks/bench_generate.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

# One core: the packing is NumPy/SciPy; keep BLAS and friends from spreading out.
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

from wrapper import AgglomerateParameters, generate_agglomerate  # noqa: E402


def timed(params, seed):
    t0 = time.perf_counter()
    agg = generate_agglomerate(params, seed)
    return time.perf_counter() - t0, agg


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--radii", type=float, nargs="*", default=[3e-3, 4e-3, 5e-3, 8e-3])
    args = parser.parse_args()

    paper = AgglomerateParameters(radius=4e-3, core_mixing=0.7)
    timed(paper, 0)  # warm up imports and caches
    runs = [timed(paper, seed) for seed in range(args.repeats)]
    times = [t for t, _ in runs]
    result = {
        "benchmark": "generate_agglomerate",
        "case": "paper agglomerate r=4 mm, m_C=0.7, both packing stages + bond network",
        "repeats": args.repeats,
        "median_s": statistics.median(times),
        "min_s": min(times),
        "max_s": max(times),
        "median_spheres": statistics.median(a.n_particles for _, a in runs),
        "median_bonds": statistics.median(len(a.bonds) for _, a in runs),
        "target_s": 1.0,
        "scaling": [],
    }
    for radius in args.radii:
        params = AgglomerateParameters(radius=radius, core_mixing=0.7)
        rows = [timed(params, seed) for seed in range(max(3, args.repeats // 2))]
        result["scaling"].append(
            {
                "radius_m": radius,
                "spheres": statistics.median(a.n_particles for _, a in rows),
                "bonds": statistics.median(len(a.bonds) for _, a in rows),
                "median_s": statistics.median(t for t, _ in rows),
                "iterations_core": statistics.median(a.properties["packing_iterations_core"] for _, a in rows),
                "iterations_all": statistics.median(a.properties["packing_iterations_all"] for _, a in rows),
            }
        )
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
