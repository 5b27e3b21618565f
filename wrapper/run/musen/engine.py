"""The MUSEN engine behind the one interface (``wrapper.run.engine``): compressions.

``prepare`` finds CMUSEN and renders MUSEN's scene and job script (``scene``) with the
test's geometry, before anything is written; the job then writes the MUSEN folder
(``OUT_DIR.musen`` beside the run folder, kept) and the run folder's ``agglomerate.data``,
executes CMUSEN there (``cmusen``) and reads its monitors and bond export into the run
folder's raw files and CSVs (``outputs``): the run folder of a LAMMPS compression, which
the analysis reads alike. CMUSEN runs its job to ``max_deformation`` (no early stop) and
is not driven for impacts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from wrapper.deck.settings import SimulationSettings, unit_direction
from wrapper.fileio import check_replaceable
from wrapper.microstructure.agglomerate import Agglomerate
from wrapper.run.engine import Job
from wrapper.run.musen.cmusen import execute_cmusen, find_cmusen
from wrapper.run.musen.outputs import RUN_FILES, musen_raw_files, run_fields, write_run_data, write_run_records
from wrapper.run.musen.scene import DEFAULT_SAVING_STEP, MUSEN_FILES, MusenInput, render_musen
from wrapper.run.outputs import region_names

TESTS = ("compression",)


def run_files(test: str) -> frozenset[str]:
    """Every file a MUSEN run folder may hold (a folder with anything else is never replaced)."""
    return RUN_FILES


class MusenJob(Job):
    """One compression in CMUSEN: see the module docstring."""

    def __init__(self, agg: Agglomerate, settings: SimulationSettings, direction: tuple[float, float, float],
                 musen: MusenInput, musen_dir: Path, executable: str, threads: int) -> None:
        self.agg, self.settings, self.musen, self.musen_dir = agg, settings, musen, musen_dir
        self.executable, self.threads = executable, threads
        self.run_info: dict[str, Any] = {"cmusen": executable, "threads": threads}
        self.record = {"engine": "musen", "direction": list(direction), "deck": musen.meta["deck"],
                       "musen": {"folder": str(musen_dir.resolve()), **self.run_info}, "units": "SI (m, s, N)"}

    def write(self, stage: Path) -> None:
        self.musen.publish(self.musen_dir)
        write_run_data(stage, self.agg, self.musen.geometry, self.settings)

    def execute(self, stage: Path) -> dict[str, Any]:
        wall = execute_cmusen(self.musen_dir, self.executable, self.threads)
        self.run_info["wall_time"] = wall
        return {"wall_time": wall}

    def read(self, stage: Path) -> dict[str, Any]:
        meta = self.musen.meta["deck"]
        raw = musen_raw_files(self.musen_dir, self.agg, meta, self.settings.compression)
        write_run_records(stage, raw, region_names(self.agg))
        return run_fields(self.musen_dir, raw, meta, self.settings.compression, self.run_info)


def prepare(test: str, agg: Agglomerate, settings: SimulationSettings, direction: Any, *, out_dir: Path,
            ranks: int = 1, progress: bool | str | None = None, musen_dir: Path | None = None,
            saving_step: float = DEFAULT_SAVING_STEP) -> MusenJob:
    """The job of a compression of ``agg`` in CMUSEN (``ranks``: its thread count), its MUSEN
    folder ``musen_dir`` (default ``OUT_DIR.musen``); CMUSEN found, the folder checked,
    nothing written."""
    executable = find_cmusen()
    musen_dir = Path(musen_dir) if musen_dir is not None else out_dir.with_name(out_dir.name + ".musen")
    check_replaceable(musen_dir, MUSEN_FILES)
    d = unit_direction(direction)
    musen = render_musen(agg, settings, d, saving_step=saving_step)
    return MusenJob(agg, settings, d, musen, musen_dir, executable, ranks)
