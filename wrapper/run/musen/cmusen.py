"""Run CMUSEN on a MUSEN folder: the MUSEN engine's *execute* (``wrapper.run.musen.engine``).

CMUSEN is MUSEN's command-line program (``CMusen/CMusen.cpp``; the CMake target and the
installed binary are called ``CMUSEN``, its usage text says ``cmusen``). Its command line
is ``CMUSEN -script=FILE [-threads=N]`` (``-key=value`` pairs; ``=`` separates key and
value, so the script's name must not hold one). It always exits with code 0, also when a
job fails, so success is judged by the files the script makes it write.

``run_musen(stage, AGGDIR, RUNDIR, settings, direction)`` compresses in MUSEN with the
MUSEN folder ``stage``: writes it (``wrapper.run.musen.scene``), runs CMUSEN there (its
output goes to ``stage/cmusen.log``) and imports the results into RUNDIR
(``wrapper.run.musen.outputs``). If CMUSEN fails, RUNDIR is still published with
``run.json`` saying ``"status": "failed"``, the error and the log's last lines, and
:class:`MusenError` is raised.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

from wrapper.deck.settings import SimulationSettings
from wrapper.errors import ParameterError
from wrapper.run.engine import run_test
from wrapper.run.folder import EngineError, log_tail
from wrapper.run.musen.scene import (
    CMUSEN_LOG,
    DEFAULT_SAVING_STEP,
    FINAL_BONDS_NAME,
    FORCE_BOTTOM_MONITOR,
    FORCE_TOP_MONITOR,
    SCRIPT_NAME,
)

#: Names CMUSEN goes by on PATH (the CMake target first).
CMUSEN_PROGRAMS = ("CMUSEN", "cmusen")
#: Files the job script makes CMUSEN write (the monitors and the text export without .gz).
CMUSEN_OUTPUTS = (f"{FORCE_TOP_MONITOR}.csv", f"{FORCE_BOTTOM_MONITOR}.csv", FINAL_BONDS_NAME)


class MusenError(EngineError):
    """CMUSEN failed; ``log_tail`` holds the last lines of its output."""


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
    outputs, and :class:`MusenError` after publishing a failed run. (``compress`` with
    ``compression.engine = "musen"`` does the same with the folder ``OUT_DIR.musen``.)
    """
    return run_test("compression", agglomerate_dir, out_dir, settings, direction, ranks=threads,
                    engine_name="musen", musen_dir=Path(stage), saving_step=saving_step)
