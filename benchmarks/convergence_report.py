"""Write docs/convergence.md from the folders of ``convergence_study.py`` (issue 7).

    .venv/bin/python benchmarks/convergence_report.py --speed-dir convergence \
        --dt-dir convergence_dt --full-dir convergence_full --out docs/convergence.md

``--speed-dir``: the speed series (time-step factor 0.2); ``--dt-dir``: the same with a
smaller time-step factor; ``--full-dir``: a study run to the final deformation without the
early stop, at the fastest speed, to compare with the early-stopped runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from wrapper.campaign.runner import load_study
from wrapper.campaign.table import study_table
from wrapper.fileio import write_text_atomic
from wrapper.plotting import pyplot, save_png
from wrapper.statistics.summary import table_markdown

CHARS = (("breakage_energy", "breakage energy [J]"), ("breakage_force", "breakage force [N]"),
         ("deformation_at_breakage", "deformation at breakage [-]"))
KEY = ["agglomerate", "direction_index"]


def _runs(folder: Path) -> pd.DataFrame:
    path = folder / "runs.csv"
    return pd.read_csv(path) if path.exists() else pd.DataFrame()


def speed_table(runs: pd.DataFrame) -> pd.DataFrame:
    ok = runs[(runs.status == "ok") & runs.broken.astype(bool)]
    out = ok.groupby(["core_mixing", "speed", "timestep_factor"]).agg(
        runs=("run_id", "size"),
        energy_J=("breakage_energy", "mean"), energy_sd=("breakage_energy", "std"),
        force_N=("breakage_force", "mean"), force_sd=("breakage_force", "std"),
        deformation=("deformation_at_breakage", "mean"), deformation_sd=("deformation_at_breakage", "std"),
        wall_s=("wall_time", "mean")).reset_index()
    # Paired ratios to the slowest speed: the same agglomerate and direction at both speeds.
    slowest = ok[ok.speed == ok.speed.min()]
    for col, name in (("breakage_energy", "energy"), ("breakage_force", "force"),
                      ("deformation_at_breakage", "deformation")):
        ratio = ok.merge(slowest[[*KEY, col]], on=KEY, suffixes=("", "_slow"))
        ratio["r"] = ratio[col] / ratio[f"{col}_slow"]
        worst = ratio.groupby(["core_mixing", "speed"])["r"].agg(lambda s: float(np.max(np.abs(s - 1))))
        out = out.join(worst.rename(f"{name}_max_dev"), on=["core_mixing", "speed"])
    return out.sort_values(["core_mixing", "speed"])


def timestep_table(coarse: pd.DataFrame, fine: pd.DataFrame) -> pd.DataFrame:
    """Paired runs at two time-step factors: characteristics and their ratio (coarse / fine)."""
    cols = ["breakage_energy", "breakage_force", "deformation_at_breakage"]
    keep = ["core_mixing", "speed", *KEY, *cols]
    c = coarse[coarse.broken.astype(bool)][keep]
    f = fine[fine.broken.astype(bool)][keep]
    m = c.merge(f, on=["core_mixing", "speed", *KEY], suffixes=("_dt0.2", "_dt0.1"))
    for col in cols:
        m[f"{col}_ratio"] = m[f"{col}_dt0.2"] / m[f"{col}_dt0.1"]
    return m.sort_values(["core_mixing", "speed", *KEY])


def contact_table(base: pd.DataFrame, items: list[str]) -> pd.DataFrame:
    """Per changed contact parameter: paired ratios of the characteristics to the defaults."""
    cols = ["breakage_energy", "breakage_force", "deformation_at_breakage"]
    rows = []
    for item in items:
        label, _, folder = item.partition("=")
        folder = Path(folder)
        changed = study_table(load_study(folder), folder)
        m = base[[*KEY, "core_mixing", *cols]].merge(changed[[*KEY, *cols]], on=KEY, suffixes=("", "_changed"))
        for _, r in m.iterrows():
            rows.append({"change": label, "core_mixing": r.core_mixing, "direction": int(r.direction_index),
                         **{f"{c}_ratio": r[f"{c}_changed"] / r[c] for c in cols}})
    return pd.DataFrame(rows)


def plot_speed(runs: pd.DataFrame, path: Path) -> Path:
    plt = pyplot()
    ok = runs[(runs.status == "ok") & runs.broken.astype(bool)]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), dpi=130)
    for ax, (col, label) in zip(axes, CHARS):
        for mc, group in ok.groupby("core_mixing"):
            for _, run in group.groupby(KEY):
                run = run.sort_values("speed")
                ax.plot(run.speed, run[col], "o-", ms=3, lw=0.8, alpha=0.6,
                        color="tab:blue" if mc < 0.5 else "tab:orange")
            mean = group.groupby("speed")[col].mean()
            ax.plot(mean.index, mean.values, "s-", lw=2, color="tab:blue" if mc < 0.5 else "tab:orange",
                    label=f"m_C = {mc:g} (mean)")
        ax.set_xscale("log")
        speeds = sorted(ok.speed.unique())
        ax.set_xticks(speeds, [f"{v:g}" for v in speeds])
        ax.xaxis.set_minor_formatter(plt.NullFormatter())
        ax.set_xlabel("platen speed [m/s]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Paper's agglomerate (r = 4 mm): one line per agglomerate and direction", fontsize=9)
    fig.tight_layout()
    return save_png(fig, path)


def early_stop_table(full_dir: Path, early: pd.DataFrame) -> pd.DataFrame:
    full = study_table(load_study(full_dir), full_dir)
    cols = ["breakage_energy", "breakage_force", "deformation_at_breakage", "n_fragments", "wall_time", "steps"]
    merged = full[[*KEY, *cols]].merge(early[[*KEY, *cols]], on=KEY, suffixes=("", "_early")).set_index(KEY)
    rows = []
    for key, r in merged.iterrows():
        rows.append({"agglomerate": key[0], "direction": key[1],
                     "energy_full_J": r.breakage_energy, "energy_early_J": r.breakage_energy_early,
                     "force_full_N": r.breakage_force, "force_early_N": r.breakage_force_early,
                     "deformation_full": r.deformation_at_breakage, "deformation_early": r.deformation_at_breakage_early,
                     "identical": bool(r.breakage_energy == r.breakage_energy_early
                                       and r.breakage_force == r.breakage_force_early
                                       and r.deformation_at_breakage == r.deformation_at_breakage_early),
                     "steps_full": int(r.steps), "steps_early": int(r.steps_early),
                     "wall_full_s": r.wall_time, "wall_early_s": r.wall_time_early})
    return pd.DataFrame(rows)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--speed-dir", type=Path, required=True)
    p.add_argument("--dt-dir", type=Path)
    p.add_argument("--full-dir", type=Path)
    p.add_argument("--contact-dir", action="append", default=[], metavar="LABEL=DIR",
                   help="a study folder with one contact parameter changed, at the fastest speed")
    p.add_argument("--notes", type=Path, help="a Markdown file of findings to put after the header")
    p.add_argument("--out", type=Path, default=Path("docs/convergence.md"))
    args = p.parse_args()
    images = args.out.parent / "images"
    images.mkdir(parents=True, exist_ok=True)
    runs = _runs(args.speed_dir)
    sections = [HEADER]
    if args.notes:
        sections.append(args.notes.read_text(encoding="utf-8"))
    table = speed_table(runs)
    table.to_csv(args.out.parent / "convergence_speed.csv", index=False)
    runs.to_csv(args.out.parent / "convergence_runs.csv", index=False)
    plot_speed(runs, images / "convergence_speed.png")
    sections += ["## Platen speed (time-step factor 0.2)", "",
                 table_markdown(table, ".4g"), "", "![speed](images/convergence_speed.png)", ""]
    if args.dt_dir and _runs(args.dt_dir).size:
        dt = timestep_table(runs, _runs(args.dt_dir))
        dt.to_csv(args.out.parent / "convergence_timestep.csv", index=False)
        sections += ["## Time step (factor 0.2 against 0.1 of the Rayleigh step)", "",
                     "Each row: one agglomerate and direction at one speed, both time steps.", "",
                     table_markdown(dt, ".4g"), ""]
    if args.full_dir and (args.full_dir / "study.json").exists():
        early = runs[runs.speed == runs.speed.max()]
        es = early_stop_table(args.full_dir, early)
        es.to_csv(args.out.parent / "convergence_early_stop.csv", index=False)
        sections += ["## Early stop against runs to 35 % deformation", "", table_markdown(es, ".6g"), ""]
    if args.contact_dir:
        base = runs[(runs.speed == runs.speed.max()) & (runs.timestep_factor == 0.2)]
        ct = contact_table(base, args.contact_dir)
        ct.to_csv(args.out.parent / "convergence_contact.csv", index=False)
        sections += [f"## Contact parameters (at {runs.speed.max():g} m/s; ratio = changed / default)", "",
                     "Defaults: friction 0.45, restitution 0.9, rolling friction 0.05.", "",
                     table_markdown(ct, ".4g"), ""]
    write_text_atomic(args.out, "\n".join(sections) + "\n")
    print(args.out)


HEADER = """# Convergence of the simulation settings

Generated by `benchmarks/convergence_report.py` (findings from `docs/convergence_findings.md`) from runs of
`benchmarks/convergence_study.py` (the study tables are in `docs/convergence_*.csv`; the
run folders are not committed). The paper's agglomerate (Table 2: r = 4 mm, about 1,300
spheres and 6,000 bonds), the first agglomerate of the `table2` study for each core mixing
ratio, 2 directions each, the early stop on. SI units. "max_dev" is the largest relative
deviation of a single run (same agglomerate, same direction) from the slowest speed.
"""


if __name__ == "__main__":
    main()
