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
from pathlib import Path
from typing import Any

from wrapper.errors import ParameterError
from wrapper.run.lammps.bond_rule import RULE_CSV
from wrapper.run.lammps.deck import DATA_NAME, DECK_NAME
from wrapper.run.lammps.driver import LOG_NAME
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
