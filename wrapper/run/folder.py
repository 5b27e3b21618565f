"""The run folder: what every engine leaves behind, the contract between run and analysis.

A run folder holds ``run.json`` (status, agglomerate, settings, deck or MUSEN job,
timings), ``agglomerate.data`` (``wrapper.run.datafile``), the records of the test
(``force.csv`` or ``impact.csv``, ``broken_bonds.csv``: ``wrapper.run.outputs``), and what
the analysis adds (:data:`ANALYSIS_FILES`); a LAMMPS run also its deck, log and the
compiled plugin it loads. Every engine writes the same files the same way
(``wrapper.run.lammps``, ``wrapper.run.musen``), so everything after the run stage reads
any engine's runs alike. This module builds the folder (:func:`build_run_folder`) and
reads its record; the engines fill it (``wrapper.run.engine``).
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
import traceback
from collections import deque
from pathlib import Path
from typing import Any, Callable

from wrapper.errors import CoreShellError, DataError, ParameterError
from wrapper.fileio import json_text, new_stage, publish, write_text_atomic
from wrapper.run.energy import ENERGY_PNG

RUN_JSON = "run.json"
#: What the analysis adds to a run folder (``wrapper.analysis``).
ANALYSIS_FILES = frozenset({"breakage.json", "force.png", "result.json", "fragments.json", "fragments.png",
                            ENERGY_PNG})


class EngineError(CoreShellError, RuntimeError):
    """A DEM engine stopped with an error; ``log_tail`` holds the last lines of its log."""

    def __init__(self, message: str, log_tail: str = "") -> None:
        super().__init__(message)
        self.log_tail = log_tail


def log_tail(path: Path, lines: int = 25) -> str:
    """The last ``lines`` lines of a text file (``""`` where it cannot be read)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return "".join(deque(fh, maxlen=lines))
    except OSError:
        return ""


def agglomerate_record(agg, folder: Path) -> dict[str, Any]:
    """What a run's ``run.json`` records of its agglomerate (any engine)."""
    return {
        "folder": str(Path(folder).resolve()),
        "seed": agg.seed,
        **({"parameters": agg.parameters.to_dict()} if agg.parameters is not None else {"model": agg.model.to_dict()}),
        "n_particles": agg.n_particles,
        "n_bonds": len(agg.bonds),
    }


def read_run_json(run_dir: str | Path) -> dict[str, Any] | None:
    """The ``run.json`` of ``run_dir`` as a dict, None where there is none (a kept deck run
    by plain ``lmp``); an empty, truncated or otherwise unreadable one (or one that is no
    JSON object) raises :class:`~wrapper.errors.DataError`."""
    path = Path(run_dir) / RUN_JSON
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise DataError(f"{path} is corrupt: not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        what = "empty" if not path.read_bytes().strip() else f"not valid JSON ({exc})"
        raise DataError(f"{path} is corrupt: {what}") from None
    if not isinstance(record, dict):
        raise DataError(f"{path} is corrupt: a JSON object was expected, got {type(record).__name__}")
    return record


def read_run_record(run_dir: str | Path) -> dict[str, Any]:
    """The ``run.json`` of a run folder: status, agglomerate, settings, deck, steps, times
    (ParameterError where there is none, DataError where it is unreadable)."""
    record = read_run_json(run_dir)
    if record is None:
        raise ParameterError(f"{Path(run_dir) / RUN_JSON} is missing: not a run folder")
    return record


def _stage_owner_gone(stage: Path) -> bool:
    """Whether the stage folder's builder (``run.json``: ``pid``, ``host``) is a process of
    this machine that no longer runs. A stage of another machine, or one without a record,
    is left alone (it may be at work)."""
    try:
        record = json.loads((stage / RUN_JSON).read_text(encoding="utf-8"))
        pid, host = int(record["stage_pid"]), record["stage_host"]
    except (OSError, ValueError, KeyError, TypeError):
        return False
    if host != socket.gethostname():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # a process of another user runs under that id
        return False
    return False


def dead_stages(out_dir: Path) -> list[Path]:
    """The stage folders beside ``out_dir`` (``.NAME.xxxxxxxx.tmp``) whose builder was
    killed (SIGKILL, a crash, a power cut)."""
    out_dir = Path(out_dir)
    parent = out_dir.resolve().parent
    if not parent.is_dir():
        return []
    return [stage for stage in parent.glob(f".{out_dir.name}.*.tmp")
            if stage.is_dir() and len(stage.name) == len(out_dir.name) + 14 and _stage_owner_gone(stage)]


def remove_dead_stages(out_dir: Path) -> list[Path]:
    """Remove the stages of killed builders beside ``out_dir`` (:func:`dead_stages`):
    they hold half a run that nothing will finish (unless resumed from a checkpoint,
    ``wrapper.run.resume``, first). Returns what was removed."""
    removed = dead_stages(out_dir)
    for stage in removed:
        shutil.rmtree(stage, ignore_errors=True)
    return removed


def running_record(record: dict[str, Any]) -> str:
    """``run.json`` of a stage at work: ``record`` with ``"status": "running"`` and the
    builder's process id and host (:func:`_stage_owner_gone` tells a killed one)."""
    return json_text({**record, "status": "running", "stage_pid": os.getpid(), "stage_host": socket.gethostname()})


def build_run_folder(out_dir: Path, record: dict[str, Any], write: Callable[[Path], None],
                     run: Callable[[Path], dict[str, Any]], log_name: str | None = None,
                     stage: Path | None = None) -> dict[str, Any]:
    """Make the run folder ``out_dir`` in a stage beside it and publish it by rename, so it
    never holds half a run: ``write(stage)`` puts the inputs there, ``run(stage)`` runs them
    and returns the fields of the finished run for ``record`` (``status`` becomes
    ``"ok"``); ``log_name``: the engine's log in the stage, if it keeps one there.

    While it works the stage's ``run.json`` says ``"status": "running"`` (with the
    builder's process id and host, so that a later run can tell a killed builder's stage
    and remove it). A run that does not finish is published too, so its evidence (the
    log, the curves so far) is kept: ``"status": "failed"`` with the error, the
    traceback's or the log's last lines for an error, ``"status": "interrupted"`` for a
    stop signal (Ctrl-C, SIGTERM); the exception is raised again. Returns ``record`` as
    written to ``run.json``.

    ``stage``: an existing stage to go on in (a run resumed from its checkpoint,
    ``wrapper.run.resume``: taken over by writing its ``run.json`` first)."""
    if stage is None:
        remove_dead_stages(out_dir)
        stage = new_stage(out_dir)
    try:
        # First: a stage killed while its inputs are written is known for a killed one too.
        write_text_atomic(stage / RUN_JSON, running_record(record))
        write(stage)
        started = time.time()
        try:
            record.update(status="ok", **run(stage))
        except BaseException as exc:
            if isinstance(exc, KeyboardInterrupt):
                record.update(status="interrupted", error=str(exc) or "interrupted by SIGINT")
            else:
                tail = getattr(exc, "log_tail", None)
                if tail is None:
                    tail = "".join(traceback.format_exc().splitlines(keepends=True)[-15:]) + "\n" + \
                        (log_tail(stage / log_name) if log_name else "")
                error = str(exc) if isinstance(exc, EngineError) else f"{type(exc).__name__}: {exc}"
                record.update(status="failed", error=error, log_tail=tail)
            record["wall_time"] = time.time() - started
            write_text_atomic(stage / RUN_JSON, json_text(record))
            publish(stage, out_dir)
            raise
        write_text_atomic(stage / RUN_JSON, json_text(record))
        publish(stage, out_dir)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return record
