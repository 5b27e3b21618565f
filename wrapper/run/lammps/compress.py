"""One compression in LAMMPS, from an agglomerate folder to a run folder.

``compress_lammps(AGGDIR, RUNDIR, settings, direction)`` renders the deck, runs it (in this
process, or on N MPI ranks), converts what the deck wrote into ``force.csv``,
``broken_bonds.csv`` and ``energy.csv`` and records ``run.json``. The run is built in a temporary folder
beside RUNDIR and renamed into place at the end, so RUNDIR never holds half a run. A run
that LAMMPS aborts is still published, with ``run.json`` saying ``"status": "failed"``,
the error and the log's last lines, and :class:`LammpsError` is raised.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from wrapper import __version__
from wrapper.deck.settings import SimulationSettings
from wrapper.fileio import check_replaceable, json_text, write_text_atomic
from wrapper.identity import code_identity
from wrapper.microstructure.io import read_agglomerate
from wrapper.microstructure.parameters import check_integer
from wrapper.run.folder import OUTCOME_JSON, PLAN_JSON, RUN_FILES, agglomerate_record, build_run_folder
from wrapper.run.lammps.deck import render_deck
from wrapper.run.lammps.driver import LOG_NAME, LammpsError, RunOutcome, RunPlan, execute, log_tail
from wrapper.run.lammps.loader import mpiexec_executable
from wrapper.run.lammps.plugin_build import plugin_library
from wrapper.run.energy import write_energy_csv
from wrapper.run.outputs import region_names, write_csvs


def _run_mpi(stage: Path, ranks: int) -> RunOutcome:
    """Run the staged deck on ``ranks`` MPI ranks with the wheel's mpiexec."""
    cmd = [mpiexec_executable(), "-n", str(ranks), sys.executable, "-m", "wrapper.run.lammps.worker", str(stage)]
    proc = subprocess.run(cmd, cwd=stage, stdout=subprocess.PIPE, stderr=None, text=True)
    outcome_path = stage / OUTCOME_JSON
    if not outcome_path.exists():
        raise LammpsError(
            f"mpiexec exited with code {proc.returncode} without a result: {proc.stdout[-500:]}",
            log_tail(stage / LOG_NAME),
        )
    outcome = json.loads(outcome_path.read_text())
    outcome_path.unlink()
    if "error" in outcome:
        raise LammpsError(outcome["error"], outcome.get("log_tail", ""))
    return RunOutcome(**outcome)


def compress_lammps(
    agglomerate_dir: str | Path,
    out_dir: str | Path,
    settings: SimulationSettings = SimulationSettings(),
    direction: Any = (0.0, 0.0, 1.0),
    *,
    ranks: int = 1,
    progress: bool | None = None,
) -> dict[str, Any]:
    """Compress the agglomerate of ``agglomerate_dir`` along ``direction``; write ``out_dir``.

    Returns the record written to ``run.json``. Raises :class:`~wrapper.errors.DataError`
    (bad agglomerate folder) or :class:`~wrapper.errors.ParameterError` (bad settings,
    direction, ranks or output folder) before anything is written, and
    :class:`LammpsError` after publishing a failed run.

    """
    ranks = check_integer("ranks", ranks, 1)
    out_dir = Path(out_dir)
    check_replaceable(out_dir, RUN_FILES)
    agglomerate_dir = Path(agglomerate_dir)
    agg = read_agglomerate(agglomerate_dir)
    deck = render_deck(agg, settings, direction)
    comp = settings.compression
    plan = RunPlan.from_meta(deck.meta, max_deformation=comp.max_deformation, early_stop=comp.early_stop,
                             early_stop_margin=comp.early_stop_margin)
    if ranks > 1:
        mpiexec_executable()  # fail before writing anything if it is missing
    if deck.plugin:
        plugin_library()  # build (or find) the compiled MUSEN models before writing anything

    record: dict[str, Any] = {
        "status": "running",
        "agglomerate": agglomerate_record(agg, agglomerate_dir),
        "settings": settings.to_dict(),
        "deck": deck.meta,
        "ranks": ranks,
        "coreshell_version": __version__,
        "model": code_identity(),  # which code made it (wrapper.identity)
        "units": "SI (m, s, N)",
    }

    def write(stage: Path) -> None:
        deck.write(stage)
        write_text_atomic(stage / PLAN_JSON, json_text(dataclasses.asdict(plan)))

    def run(stage: Path) -> dict[str, Any]:
        outcome = execute(stage, deck.setup_text, plan, progress) if ranks == 1 else _run_mpi(stage, ranks)
        curve, _ = write_csvs(stage, region_names(agg))
        write_energy_csv(stage, "compression", curve)  # the energy budget (wrapper.run.energy)
        return dict(steps_done=outcome.steps_done, stopped_early=outcome.stopped_early,
                    breakage_detected_at=outcome.breakage_detected_at, wall_time=outcome.wall_time, lammps_version=outcome.lammps_version)

    return build_run_folder(out_dir, record, write, run)
