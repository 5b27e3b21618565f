"""The run folder: what every engine leaves behind, the contract between run and analysis.

A run folder holds ``run.json`` (status, agglomerate, settings, deck or MUSEN job,
timings), ``force.csv`` and ``broken_bonds.csv`` (``wrapper.run.outputs``), and what the
analysis adds (``breakage.json``, ``force.png``, ``result.json``); a LAMMPS run also its
deck, data file, log and the compiled plugin it loads. Every engine writes the same files
the same way (``wrapper.run.lammps``, ``wrapper.run.musen``), so everything after the run
stage reads any engine's runs alike.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any, Callable

from wrapper.errors import ParameterError
from wrapper.fileio import json_text, new_stage, publish, write_text_atomic
from wrapper.run.lammps.bond_rule import RULE_CSV
from wrapper.run.lammps.deck import DATA_NAME, DECK_NAME
from wrapper.run.lammps.driver import LOG_NAME, LammpsError
from wrapper.run.lammps.plugin_build import PLUGIN_NAME
from wrapper.run.outputs import BROKEN_CSV, BROKEN_RAW, FORCE_CSV, FORCE_RAW

RUN_JSON = "run.json"
PLAN_JSON = "plan.json"
OUTCOME_JSON = "outcome.json"
#: Every file a run folder may hold (a folder with anything else is never replaced).
RUN_FILES = {
    DECK_NAME, DATA_NAME, LOG_NAME, RUN_JSON, PLAN_JSON, OUTCOME_JSON, FORCE_RAW, BROKEN_RAW,
    FORCE_CSV, BROKEN_CSV, "spheres.dump", "bonds.dump", "breakage.json", "force.png", "result.json",
    RULE_CSV, PLUGIN_NAME, "fragments.json", "fragments.png",
}



def agglomerate_record(agg, folder: Path) -> dict[str, Any]:
    """What a run's ``run.json`` records of its agglomerate (any engine)."""
    return {
        "folder": str(Path(folder).resolve()),
        "seed": agg.seed,
        **({"parameters": agg.parameters.to_dict()} if agg.parameters is not None else {"model": agg.model.to_dict()}),
        "n_particles": agg.n_particles,
        "n_bonds": len(agg.bonds),
    }


def read_run_record(run_dir: str | Path) -> dict[str, Any]:
    """The ``run.json`` of a run folder: status, agglomerate, settings, deck, steps, times."""
    path = Path(run_dir) / RUN_JSON
    if not path.is_file():
        raise ParameterError(f"{path} is missing: not a run folder")
    return json.loads(path.read_text(encoding="utf-8"))


def build_run_folder(out_dir: Path, record: dict[str, Any], write: Callable[[Path], None],
                     run: Callable[[Path], dict[str, Any]]) -> dict[str, Any]:
    """Make the run folder ``out_dir`` in a stage beside it and publish it by rename, so it
    never holds half a run: ``write(stage)`` puts the inputs there, ``run(stage)`` runs them
    and returns the fields of the finished run for ``record`` (``status`` becomes
    ``"ok"``). A LAMMPS failure is published too, ``run.json`` saying ``"status":
    "failed"`` with the error and the log's last lines, and raised again. Returns
    ``record`` as written to ``run.json``."""
    stage = new_stage(out_dir)
    try:
        write(stage)
        started = time.time()
        try:
            record.update(status="ok", **run(stage))
        except LammpsError as exc:
            record.update(status="failed", error=str(exc), log_tail=exc.log_tail, wall_time=time.time() - started)
            write_text_atomic(stage / RUN_JSON, json_text(record))
            publish(stage, out_dir)
            raise
        write_text_atomic(stage / RUN_JSON, json_text(record))
        publish(stage, out_dir)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return record
