"""``coreshell analyze RUNDIR``: breakage.json and force.png (energy.png) of one run folder.

Works on any folder the deck wrote, including a kept deck run by plain ``lmp`` or
``mpiexec -n N lmp``: it needs only ``agglomerate.data``, ``force.txt`` and
``broken_bonds.txt`` (and writes ``force.csv`` and ``broken_bonds.csv`` if they are missing).
A stage folder or an unfinished run (``run.json`` status other than ``ok``) is refused
unless ``partial`` (``wrapper.analysis.run_state``).

Where the deck recorded the energy budget (energy.txt, ``wrapper.run.energy``), breakage.json
gains it at the force peak and at breakage (``wrapper.analysis.energy``: ``budget_peak_*``,
``budget_breakage_*``) and the analysis draws energy.png; a folder without it is analysed
as before, without a budget.

The regions of the broken bonds' spheres (for the counts per region pair) come from
``broken_bonds.csv`` where it has them, else from the particles.csv of the agglomerate
folder ``run.json`` names, where that still holds the run's spheres (the same radii as the
data file); else they are unknown.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import NamedTuple

import numpy as np

from wrapper.analysis.breakage import (
    PLATENS,
    Breakage,
    FragmentHistory,
    analyze_breakage,
    platen_force,
    sphere_volumes,
)
from wrapper.analysis.energy import compression_budget, compression_samples, plot_budget, run_budget
from wrapper.analysis.run_state import check_finished, read_run_json
from wrapper.errors import DataError, ParameterError
from wrapper.fileio import json_text, write_text_atomic
from wrapper.plotting import pyplot, save_png
from wrapper.run.datafile import DATA_NAME, DataFileContents, read_data_file
from wrapper.run.energy import ENERGY_PNG, EnergyBudget
from wrapper.run.outputs import (
    BROKEN_CSV,
    FORCE_CSV,
    BrokenBonds,
    ForceCurve,
    read_broken_csv,
    read_broken_raw,
    read_force_csv,
    read_force_raw,
    read_particle_regions,
    write_csvs,
)

BREAKAGE_JSON = "breakage.json"
FORCE_PNG = "force.png"


def analyze_run(run_dir: str | Path, *, platen: str = "top", plot: bool = True, partial: bool = False) -> Breakage:
    """Analyse ``run_dir``; write ``breakage.json`` (and ``force.png`` when ``plot``).

    A stage folder or a run whose ``run.json`` status is not ``ok`` raises
    :class:`~wrapper.errors.DataError` unless ``partial``: then it is analysed as far as
    it got and breakage.json says ``"partial": true``. Corrupt or empty outputs raise
    DataError before anything is written."""
    run_dir = Path(run_dir)
    run = read_breakage(run_dir, platen=platen, partial=partial)
    data = run.result.to_dict()
    if run.partial:
        data["partial"] = True
    write_text_atomic(run_dir / BREAKAGE_JSON, json_text(data))
    if plot:
        plot_force(run.curve, run.result, run.history, run_dir / FORCE_PNG)
        if run.budget is not None:
            plot_compression_budget(run, run_dir / ENERGY_PNG)
    return run.result


class RunBreakage(NamedTuple):
    """A run folder's breakage analysis with the outputs it was computed from."""

    result: Breakage
    history: FragmentHistory
    curve: ForceCurve
    broken: BrokenBonds
    data: DataFileContents
    partial: bool = False  # an unfinished run analysed as far as it got
    budget: EnergyBudget | None = None  # the energy budget (None: the folder records none)


def read_breakage(run_dir: str | Path, *, platen: str = "top", partial: bool = False) -> RunBreakage:
    """The breakage analysis of ``run_dir`` from its output files, writing nothing but the
    CSV copies of LAMMPS's raw files where they are missing (``partial``: as
    :func:`analyze_run`)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise DataError(f"run folder {run_dir} does not exist")
    record = read_run_json(run_dir)
    is_partial = check_finished(run_dir, record, partial)
    if platen not in PLATENS:  # before any file is written
        raise ParameterError(f"platen must be one of {', '.join(PLATENS)}, got {platen!r}")
    data = read_data_file(run_dir / DATA_NAME)
    if not (run_dir / FORCE_CSV).exists() or not (run_dir / BROKEN_CSV).exists():
        curve, broken = write_csvs(run_dir, agglomerate_regions(record, data))
    else:
        curve = read_force_raw(run_dir)
        broken = read_broken_raw(run_dir, curve.timestep)
        # What the fragment analysis reads (after breakage.json is written): checked now.
        read_force_csv(run_dir)
        table = read_broken_csv(run_dir)
        # The regions it recorded when the run was made, where it holds the same bonds.
        same = np.array_equal(table.i, broken.i) and np.array_equal(table.j, broken.j)
        if same and np.all(table.region_i != "") and np.all(table.region_j != ""):
            broken = dataclasses.replace(broken, region_i=table.region_i, region_j=table.region_j)
        else:
            regions = agglomerate_regions(record, data)
            if regions is not None:
                broken = broken.with_regions(regions)
    result, history = analyze_breakage(curve, broken, data.bonds, sphere_volumes(data.radii), platen=platen)
    try:
        budget = run_budget(run_dir, "compression", curve)
    except DataError:
        if not is_partial:
            raise
        budget = None  # a run cut off between its records: analysed without its budget
    if budget is not None:
        result = dataclasses.replace(result, budget=compression_budget(budget, curve, result))
    return RunBreakage(result, history, curve, broken, data, is_partial, budget)


def agglomerate_regions(record: dict | None, data: DataFileContents) -> list[str] | None:
    """The region of every sphere from the particles.csv of the agglomerate folder that
    the run's ``record`` (its run.json) names, None where there is none (no record, a
    folder moved or gone) or it no longer holds the run's spheres (other radii than the
    run's data file ``data``)."""
    folder = ((record or {}).get("agglomerate") or {}).get("folder")
    if not isinstance(folder, str) or not (Path(folder) / "particles.csv").is_file():
        return None
    radii, regions = read_particle_regions(folder)
    if len(radii) != len(data.radii) or not np.array_equal(radii, data.radii):
        return None
    return regions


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


def plot_compression_budget(run: RunBreakage, path: Path) -> Path:
    """energy.png of a compression: its budget against the deformation, the force peak and
    breakage marked."""
    at_peak, at = compression_samples(run.budget, run.curve, run.result)
    marks = {"peak": at_peak, "breakage": at} if run.result.broken else {}
    return plot_budget(run.budget, path, marks=marks, title="energy budget of the compression")
