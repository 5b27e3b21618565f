"""Entry point for one rank of an MPI compression: ``python -m wrapper.run.lammps.worker STAGE``.

Started by ``compress(..., ranks=N)`` as ``mpiexec -n N python -m wrapper.run.lammps.worker STAGE``.
Every rank runs the same driver on the staged deck; rank 0 writes ``outcome.json``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

from wrapper.run.lammps.deck import DECK_NAME, setup_part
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
    plan = RunPlan(**json.loads((stage / "plan.json").read_text()))
    setup = setup_part((stage / DECK_NAME).read_text())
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
