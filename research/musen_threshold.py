"""How much of the gap to MUSEN's breakage energy is the paper's threshold (issue 14).

For each MUSEN reference case and a finished run of ours on it (the folders
``research/musen_compare.py --out OUT --mode NAME=...`` leaves, ``OUT/<case>/<NAME>``), the
breakage energy by the paper's criterion with the largest fragment's threshold moved
(0.95, 0.90 = the paper's, 0.85, 0.80, 0.70; fragments of fewer than 4 spheres ignored),
ours / MUSEN's; and how closely the two runs break their bonds: the broken share of the
network at fixed deformations, and the RMS difference of that share up to 35 % (or
where the shorter run ends).

    python research/musen_threshold.py --runs OUT --mode musen [--cases ../shared/musen-reference]

prints JSON (per case and means). SI units; deformation = platen travel / initial height.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wrapper.analysis.breakage import analyze_breakage, sphere_volumes
from wrapper.run.outputs import BrokenBonds, ForceCurve

THRESHOLDS = (0.95, 0.90, 0.85, 0.80, 0.70)
DEFORMATIONS = (0.10, 0.15, 0.20, 0.25, 0.30, 0.35)


def read_run_csvs(run: Path, timestep: float) -> tuple[ForceCurve, BrokenBonds]:
    """force.csv and broken_bonds.csv of a run folder (MUSEN's reference run folders hold
    only these), with steps from the times [s] and the case's time step [s]."""
    f = pd.read_csv(run / "force.csv")
    b = pd.read_csv(run / "broken_bonds.csv")
    curve = ForceCurve(step=np.rint(f.time.to_numpy() / timestep).astype(np.int64), time=f.time.to_numpy(),
                       displacement=f.displacement.to_numpy(), deformation=f.deformation.to_numpy(),
                       force_top=f.force_top.to_numpy(), force_bottom=f.force_bottom.to_numpy(),
                       bonds_intact=f.bonds_intact.to_numpy().astype(np.int64))
    i, j = b.i.to_numpy().astype(np.int64), b.j.to_numpy().astype(np.int64)
    broken = BrokenBonds(step=np.rint(b.time.to_numpy() / timestep).astype(np.int64), time=b.time.to_numpy(),
                         i=np.minimum(i, j), j=np.maximum(i, j))
    return curve, broken


def broken_share(curve: ForceCurve, n_bonds: int) -> np.ndarray:
    return 1.0 - curve.bonds_intact / n_bonds


def compare_case(case: Path, ours: Path) -> dict[str, Any]:
    particles = pd.read_csv(case / "agglomerate" / "particles.csv")
    bonds = pd.read_csv(case / "agglomerate" / "bonds.csv")[["i", "j"]].to_numpy()
    volumes = sphere_volumes(particles.radius.to_numpy())
    timestep = json.loads((case / "case.json").read_text())["timestep"]
    runs = {"musen": read_run_csvs(case / "run", timestep), "ours": read_run_csvs(ours, timestep)}
    out: dict[str, Any] = {"case": case.name, "energy_ratio": {}, "energy_ours": {}, "energy_musen": {}}
    largest_m = None  # MUSEN's largest fragment share at every sample (no threshold in it)
    for threshold in THRESHOLDS:
        key = f"{threshold:.2f}"
        for name, (curve, broken) in runs.items():
            result, history = analyze_breakage(curve, broken, bonds, volumes, max_largest_fraction=threshold)
            out[f"energy_{name}"][key] = result.breakage_energy
            if name == "musen":
                largest_m = history.largest_fraction
        e_m, e_o = out["energy_musen"][key], out["energy_ours"][key]
        out["energy_ratio"][key] = None if e_m is None or e_o is None else e_o / e_m
    (f_m, _), (f_o, _) = runs["musen"], runs["ours"]
    share_m, share_o = broken_share(f_m, len(bonds)), broken_share(f_o, len(bonds))
    # Up to where both runs go (ours may stop early after breakage, compression.early_stop).
    grid = np.linspace(0.0, min(0.35, f_m.deformation.max(), f_o.deformation.max()), 141)
    s_m = np.interp(grid, f_m.deformation, share_m)
    s_o = np.interp(grid, f_o.deformation, share_o)
    out["broken_share_musen"] = {f"{d:.2f}": float(np.interp(d, grid, s_m)) for d in DEFORMATIONS if d <= grid[-1]}
    out["broken_share_ours"] = {f"{d:.2f}": float(np.interp(d, grid, s_o)) for d in DEFORMATIONS if d <= grid[-1]}
    out["broken_share_rms"] = float(np.sqrt(np.mean((s_o - s_m) ** 2)))
    out["broken_share_compared_to"] = float(grid[-1])
    band = (largest_m > 0.88) & (largest_m < 0.95)
    out["musen_deformation_with_largest_in_0.88_0.95"] = float(np.sum(np.diff(f_m.deformation, prepend=0.0)[band]))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default=str(Path(__file__).resolve().parents[2] / "shared" / "musen-reference"))
    p.add_argument("--runs", required=True, help="the --out folder of research/musen_compare.py")
    p.add_argument("--mode", default="musen")
    args = p.parse_args(argv)
    rows = []
    for case in sorted(Path(args.cases).iterdir()):
        run = Path(args.runs) / case.name / args.mode
        if (case / "run" / "force.csv").is_file() and (run / "force.csv").is_file():
            rows.append(compare_case(case, run))
    if not rows:
        print(f"no finished runs of mode {args.mode!r} under {args.runs}", file=sys.stderr)
        return 2
    means = {}
    for threshold in THRESHOLDS:
        key = f"{threshold:.2f}"
        ratios = [r["energy_ratio"][key] for r in rows if r["energy_ratio"][key] is not None]
        e_o = [r["energy_ours"][key] for r in rows]
        e_m = [r["energy_musen"][key] for r in rows]
        both = [(o, m) for o, m in zip(e_o, e_m) if o is not None and m is not None]
        means[key] = {"mean_ratio": float(np.mean(ratios)) if ratios else None,
                      "worst_ratio": float(max(ratios, key=lambda x: abs(np.log(x)))) if ratios else None,
                      "ratio_of_means": float(sum(o for o, _ in both) / sum(m for _, m in both)) if both else None,
                      "cases_broken_both": len(both)}
    summary = {"mode": args.mode, "cases": rows, "means": means,
               "broken_share_rms_mean": float(np.mean([r["broken_share_rms"] for r in rows]))}
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
