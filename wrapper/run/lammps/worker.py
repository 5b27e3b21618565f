"""Entry point for one rank of an MPI run: ``python -m wrapper.run.lammps.worker STAGE``.

Started by the LAMMPS engine (``compress(..., ranks=N)``) as ``mpiexec -n N python -m
wrapper.run.lammps.worker STAGE``. Every rank runs the same driver on the staged deck, from
the stage's ``plan.json`` (the deck's parts as data: its setup is the deck file's first
``setup_chars`` characters); rank 0 writes ``outcome.json``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

from wrapper.fileio import json_text, write_text_atomic
from wrapper.run.lammps.driver import LammpsError, RunPlan, execute


def _rank() -> int:
    import os

    for var in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK"):
        if var in os.environ:
            return int(os.environ[var])
    return 0


def main(argv: list[str]) -> int:
    stage = Path(argv[0])
    plan = RunPlan.from_dict(json.loads((stage / "plan.json").read_text()))
    setup = (stage / plan.deck).read_text(encoding="utf-8")[:plan.setup_chars]
    try:
        outcome = execute(stage, setup, plan)
        result = dataclasses.asdict(outcome)
        code = 0
    except LammpsError as exc:
        result = {"error": str(exc), "log_tail": exc.log_tail}
        code = 1
    if _rank() == 0:
        write_text_atomic(stage / "outcome.json", json_text(result))
    return code


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
