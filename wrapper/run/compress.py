"""One compression, from an agglomerate folder to a run folder, in the chosen engine.

``compress(AGGDIR, RUNDIR, settings, direction)`` runs the test ``compression`` in the
engine that ``settings.compression.engine`` names, through the one interface of
``wrapper.run.engine`` (as ASE's file-I/O calculators: write the input, execute, read the
results); every engine leaves the same run folder (``wrapper.run.folder``):

``lammps`` (``wrapper.run.lammps``)  the deck (``deck``), the driver (``driver``, or MPI
                                     ranks through ``worker``), ``outputs`` -> the CSVs
``musen``  (``wrapper.run.musen``)   the scene and job script (``scene``), CMUSEN
                                     (``cmusen``), its monitors -> the CSVs (``outputs``)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from wrapper.deck.settings import SimulationSettings
from wrapper.run.engine import run_test


def compress(
    agglomerate_dir: str | Path,
    out_dir: str | Path,
    settings: SimulationSettings = SimulationSettings(),
    direction: Any = (0.0, 0.0, 1.0),
    *,
    ranks: int = 1,
    progress: bool | None = None,
    checkpoint_every: int | None = None,
) -> dict[str, Any]:
    """Compress the agglomerate of ``agglomerate_dir`` along ``direction``; write ``out_dir``.

    Returns the record written to ``run.json``. Raises :class:`~wrapper.errors.DataError`
    (bad agglomerate folder) or :class:`~wrapper.errors.ParameterError` (bad settings,
    direction, ranks or output folder) before anything is written, and the engine's error
    (:class:`~wrapper.run.lammps.driver.LammpsError`,
    :class:`~wrapper.run.musen.cmusen.MusenError`) after publishing a failed run.

    ``ranks``: MPI ranks of LAMMPS, or CMUSEN's thread count. With
    ``settings.compression.engine = "musen"`` MUSEN's own folder (scene, job script,
    CMUSEN's outputs) is kept beside the run folder as ``OUT_DIR.musen``.

    ``checkpoint_every`` N: LAMMPS writes a checkpoint every N steps (the run's results are
    the same), from which ``wrapper.run.resume.resume`` continues the run if it is killed
    (``wrapper.run.lammps.checkpoint``); a finished run removes them.
    """
    return run_test("compression", agglomerate_dir, out_dir, settings, direction, ranks=ranks, progress=progress,
                    **checkpoint_option(settings, checkpoint_every))


def checkpoint_option(settings: SimulationSettings, every: int | None) -> dict[str, Any]:
    """The engine option of ``checkpoint_every`` (none where it is None); checkpoints are
    LAMMPS's only."""
    if every is None:
        return {}
    if settings.compression.engine != "lammps":
        from wrapper.errors import ParameterError

        raise ParameterError("checkpoints are LAMMPS's: compression.engine must be lammps")
    return {"checkpoint_every": every}
