"""Benchmark of one compression of the paper's agglomerate.

Prints JSON: steps per second of the driver (lammps Python module, in this process) and
its overhead against the plain ``lmp`` executable on the same deck for the same steps,
measured alternately in one run (medians of --repeats each).

With ``--profiles``, the cost per step of settings profiles instead, measured alternately
in one run: ``lammps`` (the LAMMPS-native model), ``granular`` (the compiled bond and
rolling with LAMMPS's granular contacts, the default before) and ``default`` (MUSEN's
bond, contacts and rolling compiled into LAMMPS), each relative to ``lammps``, the
default's speed-up and its cost against ``granular`` (target <= 0.6); and
LAMMPS's own timing breakdown (Pair, Bond, Neigh, Comm, Modify, ... as % of the loop) of
each profile's deck run once by plain ``lmp`` for the same steps, with the bond style's
cost per bond and step. (The retired driver-side ``musen`` profile measured 2.29 ms per
step where the default took 0.47, docs/compression.md.)

    .venv/bin/python benchmarks/bench_compress.py [--repeats 3] [--deformation 0.004]
    .venv/bin/python benchmarks/bench_compress.py --profiles [--repeats 5] [--deformation 0.01]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from wrapper import AgglomerateParameters, generate_agglomerate  # noqa: E402
from wrapper.deck.settings import SimulationSettings  # noqa: E402
from wrapper.microstructure.io import write_agglomerate  # noqa: E402
from wrapper.run import compress  # noqa: E402
from wrapper.run.lammps.loader import lmp_executable  # noqa: E402

#: what a run folder's deck reads besides itself: the data and the plugin library the
#: default model loads (each copied where present)
DECK_INPUTS = ("agglomerate.data", "musen_plugin.so")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--deformation", type=float, default=0.004)
    parser.add_argument("--profiles", action="store_true", help="cost per step of the settings profiles")
    args = parser.parse_args()
    if args.profiles:
        profiles(args.repeats, args.deformation)
        return

    work = Path(tempfile.mkdtemp(prefix="bench_compress."))
    try:
        agg = generate_agglomerate(AgglomerateParameters(core_mixing=0.7), 0)
        write_agglomerate(agg, work / "agg")
        settings = SimulationSettings().replace("compression", max_deformation=args.deformation)
        ours, plain, totals = [], [], []
        record = None
        for k in range(args.repeats):
            t0 = time.perf_counter()
            record = compress(work / "agg", work / f"run{k}", settings, progress=False)
            totals.append(time.perf_counter() - t0)
            ours.append(record["wall_time"])
            rerun = work / f"lmp{k}"
            rerun.mkdir()
            for name in ("in.compress", *DECK_INPUTS):
                if (work / f"run{k}" / name).is_file():
                    shutil.copy(work / f"run{k}" / name, rerun / name)
            t0 = time.perf_counter()
            subprocess.run([lmp_executable(), "-in", "in.compress", "-log", "log.lammps", "-screen", "none"],
                           cwd=rerun, check=True)
            plain.append(time.perf_counter() - t0)
        steps = record["steps_done"]
        result = {
            "benchmark": "compress",
            "case": "paper agglomerate r=4 mm, m_C=0.7, seed 0, default settings",
            "spheres": agg.n_particles,
            "bonds": len(agg.bonds),
            "steps": steps,
            "timestep_s": record["deck"]["timestep"],
            "repeats": args.repeats,
            "driver_run_s_median": statistics.median(ours),
            "compress_total_s_median": statistics.median(totals),
            "lmp_executable_s_median": statistics.median(plain),
            "steps_per_s_driver": steps / statistics.median(ours),
            "steps_per_s_lmp": steps / statistics.median(plain),
            "overhead_driver_vs_lmp": statistics.median(ours) / statistics.median(plain) - 1.0,
            "overhead_total_vs_lmp": statistics.median(totals) / statistics.median(plain) - 1.0,
            "target_overhead": 0.03,
        }
        print(json.dumps(result, indent=2))
    finally:
        shutil.rmtree(work, ignore_errors=True)


#: Settings compared by --profiles: name -> tables for SimulationSettings.from_mapping.
PROFILES = {
    "lammps": {"profile": "lammps"},
    "granular": {"profile": "granular"},
    "default": {},
}


def lammps_breakdown(run_dir: Path, steps: int, bonds: int) -> dict:
    """Run the deck of ``run_dir`` with plain lmp as one ``run`` and read LAMMPS's
    timing table: seconds and % of the loop per section, and ns per bond and step."""
    work = run_dir.with_name(run_dir.name + "_lmp")
    work.mkdir()
    for item in run_dir.iterdir():
        if item.name in DECK_INPUTS:
            shutil.copy(item, work / item.name)
    plan = json.loads((run_dir / "plan.json").read_text())  # the deck's parts as data
    deck = (run_dir / "in.compress").read_text()[:plan["setup_chars"]] + f"timer full\nrun {steps}\n"
    (work / "in.bench").write_text(deck)
    subprocess.run([lmp_executable(), "-in", "in.bench", "-log", "log.bench", "-screen", "none"], cwd=work,
                   check=True)
    table: dict[str, dict[str, float]] = {}
    loop = None
    for line in (work / "log.bench").read_text().splitlines():
        if line.startswith("Loop time of"):
            loop = float(line.split()[3])
        # Section | min time | avg time | max time | %varavg | [%CPU |] %total
        parts = [p.strip() for p in line.split("|")]
        if len(parts) >= 6 and parts[0] in ("Pair", "Bond", "Neigh", "Comm", "Output", "Modify", "Other"):
            table[parts[0]] = {"seconds": float(parts[2]), "percent": float(parts[-1])}
    shutil.rmtree(work, ignore_errors=True)
    bond_s = table.get("Bond", {}).get("seconds", 0.0)
    return {"loop_seconds": loop, "sections": table, "ns_per_bond_step": 1e9 * bond_s / (steps * bonds)}


def profiles(repeats: int, deformation: float) -> None:
    work = Path(tempfile.mkdtemp(prefix="bench_profiles."))
    try:
        agg = generate_agglomerate(AgglomerateParameters(core_mixing=0.7), 0)
        write_agglomerate(agg, work / "agg")
        per_step: dict[str, list[float]] = {name: [] for name in PROFILES}
        steps = 0
        breakdown = {}
        for k in range(repeats):
            for name, tables in PROFILES.items():
                tables = {**tables, "compression": {**tables.get("compression", {}), "max_deformation": deformation}}
                settings = SimulationSettings.from_mapping(tables)
                record = compress(work / "agg", work / f"{name}{k}", settings, progress=False)
                steps = record["steps_done"]
                per_step[name].append(record["wall_time"] / steps)
                if k == 0:
                    breakdown[name] = lammps_breakdown(work / f"{name}{k}", steps, len(agg.bonds))
                shutil.rmtree(work / f"{name}{k}")
        median = {name: statistics.median(v) for name, v in per_step.items()}
        result = {
            "benchmark": "compress_profiles",
            "case": "paper agglomerate r=4 mm, m_C=0.7, seed 0, first steps (no bond broken yet)",
            "spheres": agg.n_particles,
            "bonds": len(agg.bonds),
            "steps": steps,
            "repeats": repeats,
            "ms_per_step_median": {name: 1e3 * v for name, v in median.items()},
            "cost_vs_lammps": {name: v / median["lammps"] for name, v in median.items()},
            "speedup_of_default": {"vs_lammps": median["lammps"] / median["default"],
                                   "vs_granular": median["granular"] / median["default"]},
            "default_vs_granular": median["default"] / median["granular"],
            "targets": {"default_vs_lammps_at_least": 2.0, "default_vs_granular_at_most": 0.6},
            "lammps_timing_one_run": breakdown,
        }
        print(json.dumps(result, indent=2))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
