"""Three agglomerates, each compressed in two directions: breakage energy against m_C.

    python docs/examples/breakage_energy.py --out python-demo

A driver script for the ``wrapper`` Python API (docs/python.md): generate, compress,
analyse, tabulate, plot. Every run folder is kept under OUT, so the script can be
stopped and run again: a finished step is not repeated. SI units throughout.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

import wrapper as cs
from wrapper.plotting import pyplot, save_png


def main(out: str | Path = "python-demo", *, radius: float = 2.5e-3, r_large: float = 0.5e-3,
         r_small: float = 0.25e-3, core_mixings: tuple[float, ...] = (0.1, 0.5, 0.9), n_directions: int = 2,
         seed: int = 2024, speed: float = 0.5, max_deformation: float = 0.35) -> pd.DataFrame:
    out = Path(out)
    # The default model: MUSEN's (the paper's engine's, docs/musen.md), compiled into LAMMPS;
    # stopping soon after breakage.
    settings = cs.SimulationSettings.from_mapping({
        "compression": {"speed": speed, "max_deformation": max_deformation, "early_stop": True},
    })
    rows = []
    for k, core_mixing in enumerate(core_mixings):
        params = cs.AgglomerateParameters(radius=radius, r_large=r_large, r_small=r_small, core_mixing=core_mixing)
        agg_dir = out / f"agg_mC{core_mixing:g}"
        if not (agg_dir / "summary.json").exists():
            cs.write_agglomerate(cs.generate_agglomerate(params, seed=seed + k), agg_dir)
        for d, direction in enumerate(cs.directions(n_directions)):
            run_dir = out / f"run_mC{core_mixing:g}_d{d}"
            if not (run_dir / "run.json").exists():
                cs.compress(agg_dir, run_dir, settings, direction)
            result = cs.analyze_run(run_dir)  # writes breakage.json and force.png
            rows.append({"core_mixing": core_mixing, "seed": seed + k, "direction": d, "broken": result.broken,
                         "breakage_energy_J": result.breakage_energy, "breakage_force_N": result.breakage_force,
                         "deformation_at_breakage": result.deformation_at_breakage})
    table = pd.DataFrame(rows)
    table.to_csv(out / "breakage.csv", index=False)

    fig, ax = pyplot().subplots(figsize=(4.5, 3.2))
    broken = table[table.broken]
    ax.plot(broken.core_mixing, broken.breakage_energy_J * 1e3, "o", alpha=0.6, label="run")
    means = broken.groupby("core_mixing").breakage_energy_J.mean()
    ax.plot(means.index, means.values * 1e3, "k-", label="mean")
    ax.set_xlabel("core mixing ratio $m_C$")
    ax.set_ylabel("breakage energy [mJ]")
    ax.legend()
    save_png(fig, out / "breakage_energy.png")
    return table


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="python-demo", help="folder for agglomerates, runs, table and figure")
    args = parser.parse_args()
    print(main(args.out).to_string(index=False))
