"""``coreshell analyze RUNDIR``: breakage.json and force.png of one run folder.

Works on any folder the deck wrote, including a kept deck run by plain ``lmp`` or
``mpiexec -n N lmp``: it needs only ``agglomerate.data``, ``force.txt`` and
``broken_bonds.txt`` (and writes ``force.csv`` and ``broken_bonds.csv`` if they are missing).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from wrapper.analysis.breakage import Breakage, FragmentHistory, analyze_breakage, platen_force, sphere_volumes
from wrapper.run.lammps.deck import DATA_NAME
from wrapper.errors import DataError
from wrapper.fileio import json_text, write_text_atomic
from wrapper.plotting import pyplot, save_png
from wrapper.run.outputs import (
    BROKEN_CSV,
    FORCE_CSV,
    BrokenBonds,
    DataFileContents,
    ForceCurve,
    read_broken_raw,
    read_data_file,
    read_force_raw,
    write_csvs,
)

BREAKAGE_JSON = "breakage.json"
FORCE_PNG = "force.png"


def analyze_run(run_dir: str | Path, *, platen: str = "top", plot: bool = True) -> Breakage:
    """Analyse ``run_dir``; write ``breakage.json`` (and ``force.png`` when ``plot``)."""
    run_dir = Path(run_dir)
    run = read_breakage(run_dir, platen=platen)
    write_text_atomic(run_dir / BREAKAGE_JSON, json_text(run.result.to_dict()))
    if plot:
        plot_force(run.curve, run.result, run.history, run_dir / FORCE_PNG)
    return run.result


class RunBreakage(NamedTuple):
    """A run folder's breakage analysis with the outputs it was computed from."""

    result: Breakage
    history: FragmentHistory
    curve: ForceCurve
    broken: BrokenBonds
    data: DataFileContents


def read_breakage(run_dir: str | Path, *, platen: str = "top") -> RunBreakage:
    """The breakage analysis of ``run_dir`` from its output files, writing nothing but the
    CSV copies of LAMMPS's raw files where they are missing."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise DataError(f"run folder {run_dir} does not exist")
    data = read_data_file(run_dir / DATA_NAME)
    if not (run_dir / FORCE_CSV).exists() or not (run_dir / BROKEN_CSV).exists():
        curve, broken = write_csvs(run_dir)
    else:
        curve = read_force_raw(run_dir)
        broken = read_broken_raw(run_dir, curve.timestep)
    result, history = analyze_breakage(curve, broken, data.bonds, sphere_volumes(data.radii), platen=platen)
    return RunBreakage(result, history, curve, broken, data)


def plot_force(curve: ForceCurve, result: Breakage, history: FragmentHistory, path: Path) -> Path:
    """Force against deformation with the breakage point marked (the paper's Figure 3)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=150)
    ax.plot(curve.deformation * 100, curve.force_top, lw=1.0, color="tab:blue", label="upper platen")
    ax.plot(curve.deformation * 100, curve.force_bottom, lw=0.8, color="tab:gray", alpha=0.7, label="lower platen")
    if result.broken:
        eps = result.deformation_at_breakage * 100
        ax.axvline(eps, color="tab:red", ls="--", lw=1.0,
                   label=f"breakage: {eps:.2f} %, {result.breakage_force:.3g} N, {result.breakage_energy:.3g} J")
        force = platen_force(curve, result.platen)
        k = int((curve.deformation <= result.deformation_at_breakage).sum())
        peak = int(force[:k].argmax())
        ax.plot(curve.deformation[peak] * 100, force[peak], "o", color="tab:red", ms=4)
    else:
        ax.set_title("not broken within the run", fontsize=9)
    ax.set_xlabel("deformation [%]")
    ax.set_ylabel("platen force [N]")
    ax.set_xlim(0, curve.deformation[-1] * 100)
    ax.set_ylim(bottom=min(0.0, float(curve.force_top.min())))
    ax.legend(fontsize=8, loc="best")
    ax2 = ax.twinx()
    ax2.plot(curve.deformation * 100, curve.bonds_intact, color="tab:green", lw=0.8, alpha=0.6)
    ax2.set_ylabel("intact bonds", color="tab:green")
    fig.tight_layout()
    return save_png(fig, path)
