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

from wrapper.analysis.breakage import MIN_FRAGMENT_PARTICLES, breakage_energy, fragment_history, sphere_volumes

THRESHOLDS = (0.95, 0.90, 0.85, 0.80, 0.70)
DEFORMATIONS = (0.10, 0.15, 0.20, 0.25, 0.30, 0.35)


def run_history(run: Path, bonds: np.ndarray, volumes: np.ndarray, threshold: float) -> tuple[pd.DataFrame, Any]:
    """The force curve of a run folder and its fragment history at ``threshold``."""
    force = pd.read_csv(run / "force.csv")
    broken = pd.read_csv(run / "broken_bonds.csv")
    index = {tuple(sorted(pair)): k for k, pair in enumerate(bonds.tolist())}
    times = force.time.to_numpy()
    sample = np.full(len(bonds), len(times))
    for t, i, j in broken[["time", "i", "j"]].itertuples(index=False):
        k = index.get(tuple(sorted((int(i), int(j)))))
        if k is not None:
            sample[k] = min(sample[k], int(np.searchsorted(times, t)))
    history = fragment_history(len(volumes), bonds, volumes, sample, len(times),
                               min_particles=MIN_FRAGMENT_PARTICLES, max_largest_fraction=threshold)
    return force, history


def energy_at(force: pd.DataFrame, history: Any) -> float | None:
    """Energy [J] up to the first sample that meets the criterion (None: never)."""
    hits = np.flatnonzero(np.asarray(history.broken))
    if not len(hits):
        return None
    return breakage_energy(force.displacement.to_numpy(), force.force_top.to_numpy(), int(hits[0]))


def broken_share(force: pd.DataFrame, n_bonds: int) -> np.ndarray:
    return 1.0 - force.bonds_intact.to_numpy() / n_bonds


def compare_case(case: Path, ours: Path) -> dict[str, Any]:
    particles = pd.read_csv(case / "agglomerate" / "particles.csv")
    bonds = pd.read_csv(case / "agglomerate" / "bonds.csv")[["i", "j"]].to_numpy()
    volumes = sphere_volumes(particles.radius.to_numpy())
    out: dict[str, Any] = {"case": case.name, "energy_ratio": {}, "energy_ours": {}, "energy_musen": {}}
    for threshold in THRESHOLDS:
        f_m, h_m = run_history(case / "run", bonds, volumes, threshold)
        f_o, h_o = run_history(ours, bonds, volumes, threshold)
        e_m, e_o = energy_at(f_m, h_m), energy_at(f_o, h_o)
        key = f"{threshold:.2f}"
        out["energy_musen"][key], out["energy_ours"][key] = e_m, e_o
        out["energy_ratio"][key] = None if e_m is None or e_o is None else e_o / e_m
    f_m, h_m = run_history(case / "run", bonds, volumes, 0.90)
    f_o, _ = run_history(ours, bonds, volumes, 0.90)
    largest_m = np.asarray(h_m.largest_fraction)
    share_m, share_o = broken_share(f_m, len(bonds)), broken_share(f_o, len(bonds))
    # Up to where both runs go (ours may stop early after breakage, compression.early_stop).
    grid = np.linspace(0.0, min(0.35, f_m.deformation.max(), f_o.deformation.max()), 141)
    s_m = np.interp(grid, f_m.deformation.to_numpy(), share_m)
    s_o = np.interp(grid, f_o.deformation.to_numpy(), share_o)
    out["broken_share_musen"] = {f"{d:.2f}": float(np.interp(d, grid, s_m)) for d in DEFORMATIONS if d <= grid[-1]}
    out["broken_share_ours"] = {f"{d:.2f}": float(np.interp(d, grid, s_o)) for d in DEFORMATIONS if d <= grid[-1]}
    out["broken_share_rms"] = float(np.sqrt(np.mean((s_o - s_m) ** 2)))
    out["broken_share_compared_to"] = float(grid[-1])
    d_m = f_m.deformation.to_numpy()
    band = (largest_m > 0.88) & (largest_m < 0.95)
    out["musen_deformation_with_largest_in_0.88_0.95"] = float(np.sum(np.diff(d_m, prepend=0.0)[band]))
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
