"""Compress an agglomerate in MUSEN: export, run CMUSEN, import into a run folder.

CMUSEN is MUSEN's command-line program (``CMusen/CMusen.cpp``; the CMake target and the
installed binary are called ``CMUSEN``, its usage text says ``cmusen``). Its command line
is ``CMUSEN -script=FILE [-threads=N]`` (``-key=value`` pairs; ``=`` separates key and
value, so the script's name must not hold one). It always exits with code 0, also when a
job fails, so success is judged by the files the script makes it write.

``run_musen(stage, AGGDIR, RUNDIR, settings, direction)`` writes the MUSEN folder
``stage`` (``wrapper.run.musen.scene``), runs CMUSEN there (its output goes to
``stage/cmusen.log``) and imports the results into RUNDIR (``wrapper.run.musen.outputs``).
If CMUSEN fails, RUNDIR is still published with ``run.json`` saying ``"status":
"failed"``, the error and the log's last lines, and :class:`MusenError` is raised.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

from wrapper import __version__
from wrapper.run.musen.scene import (
    CMUSEN_LOG,
    DEFAULT_SAVING_STEP,
    SCRIPT_NAME,
    export_musen,
)
from wrapper.deck.settings import SimulationSettings, unit_direction
from wrapper.errors import CoreShellError, ParameterError
from wrapper.fileio import check_replaceable, json_text, new_stage, publish, write_text_atomic
from wrapper.microstructure.parameters import check_integer
from wrapper.run.folder import RUN_FILES, RUN_JSON
from wrapper.run.lammps.driver import log_tail
from wrapper.run.musen.outputs import FORCE_BOTTOM_CSV, FORCE_TOP_CSV, import_musen

#: Names CMUSEN goes by on PATH (the CMake target first).
CMUSEN_PROGRAMS = ("CMUSEN", "cmusen")
#: Files the job script makes CMUSEN write (the text export without .gz).
CMUSEN_OUTPUTS = (FORCE_TOP_CSV, FORCE_BOTTOM_CSV, "final_bonds.txt")


class MusenError(CoreShellError, RuntimeError):
    """CMUSEN failed; ``log_tail`` holds the last lines of its output."""

    def __init__(self, message: str, log_tail: str = "") -> None:
        super().__init__(message)
        self.log_tail = log_tail


def find_cmusen() -> str:
    """The path of CMUSEN on PATH, or a :class:`ParameterError` saying it is missing."""
    for name in CMUSEN_PROGRAMS:
        path = shutil.which(name)
        if path:
            return path
    raise ParameterError(
        "CMUSEN not found on PATH: install MUSEN's command-line program or use the LAMMPS engine"
    )


def cmusen_command(executable: str, threads: int = 1) -> list[str]:
    """CMUSEN's command line for the folder's job script (run in that folder)."""
    return [executable, f"-script={SCRIPT_NAME}", f"-threads={int(threads)}"]


def missing_outputs(folder: Path) -> list[str]:
    """The files of ``CMUSEN_OUTPUTS`` that are absent or empty in ``folder``."""
    return [name for name in CMUSEN_OUTPUTS
            if not (Path(folder) / name).is_file() or (Path(folder) / name).stat().st_size == 0]


def execute_cmusen(folder: Path, executable: str, threads: int = 1) -> float:
    """Run the job script of ``folder`` in it; return the wall time [s].

    Standard output and error go to ``folder/cmusen.log``. Raises :class:`MusenError`
    with the log's last lines when CMUSEN exits with an error or leaves an output missing.
    """
    folder = Path(folder)
    started = time.perf_counter()
    with open(folder / CMUSEN_LOG, "w", encoding="utf-8") as log:
        try:
            proc = subprocess.run(cmusen_command(executable, threads), cwd=folder, stdout=log,
                                  stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        except OSError as exc:
            raise MusenError(f"CMUSEN could not start: {exc}") from None
    wall = time.perf_counter() - started
    missing = missing_outputs(folder)
    if proc.returncode != 0 or missing:
        reason = f"exited with code {proc.returncode}" if proc.returncode != 0 else "failed"
        detail = f" without writing {', '.join(missing)}" if missing else ""
        raise MusenError(f"CMUSEN {reason}{detail}", log_tail(folder / CMUSEN_LOG))
    return wall


def _publish_failure(out_dir: Path, record: dict[str, Any]) -> None:
    """A run folder holding only ``run.json`` (status failed), like a failed LAMMPS run."""
    stage = new_stage(out_dir)
    try:
        write_text_atomic(stage / RUN_JSON, json_text(record))
        publish(stage, out_dir)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def run_musen(
    stage: str | Path,
    agglomerate_dir: str | Path,
    out_dir: str | Path,
    settings: SimulationSettings = SimulationSettings(),
    direction: Any = (0.0, 0.0, 1.0),
    *,
    threads: int = 1,
    saving_step: float = DEFAULT_SAVING_STEP,
) -> dict[str, Any]:
    """Compress the agglomerate of ``agglomerate_dir`` in MUSEN; write the run folder ``out_dir``.

    ``stage`` becomes the MUSEN folder (scene, script, bond map, then CMUSEN's files and
    ``cmusen.log``); it is kept. Returns the record written to ``out_dir/run.json``.
    Raises :class:`ParameterError` (CMUSEN missing, bad settings or folders) before
    anything is written, :class:`~wrapper.errors.DataError` for a bad agglomerate or
    outputs, and :class:`MusenError` after publishing a failed run.
    """
    executable = find_cmusen()
    threads = check_integer("threads", threads, 1)
    stage, out_dir = Path(stage), Path(out_dir)
    check_replaceable(out_dir, RUN_FILES)
    d = unit_direction(direction)
    export_musen(agglomerate_dir, stage, settings, d, saving_step=saving_step)
    run_info = {"cmusen": executable, "threads": threads}
    try:
        wall = execute_cmusen(stage, executable, threads)
    except MusenError as exc:
        _publish_failure(out_dir, {
            "status": "failed", "engine": "musen", "error": str(exc), "log_tail": exc.log_tail,
            "musen": {"folder": str(stage.resolve()), **run_info},
            "settings": settings.to_dict(), "direction": list(d), "coreshell_version": __version__,
            "units": "SI (m, s, N)",
        })
        raise
    return import_musen(stage, agglomerate_dir, out_dir, settings, d,
                        extra={**run_info, "wall_time": wall})
