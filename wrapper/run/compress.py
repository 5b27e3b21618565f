"""One compression, from an agglomerate folder to a run folder, in the chosen engine.

``compress(AGGDIR, RUNDIR, settings, direction)`` hands the work to the engine that
``settings.compression.engine`` names. Each engine is one package with the same three
steps behind it (as ASE's file-I/O calculators: write the input, execute, read the
results) and leaves the same run folder (``wrapper.run.folder``):

``lammps`` (``wrapper.run.lammps``)  the deck (``deck``), the driver (``driver``, or MPI
                                     ranks through ``worker``), ``outputs`` -> the CSVs
``musen``  (``wrapper.run.musen``)   the scene and job script (``scene``), CMUSEN
                                     (``cmusen``), its monitors -> the CSVs (``outputs``)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from wrapper.deck.settings import SimulationSettings
from wrapper.microstructure.parameters import check_integer


def compress(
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
    direction, ranks or output folder) before anything is written, and the engine's error
    (:class:`~wrapper.run.lammps.driver.LammpsError`,
    :class:`~wrapper.run.musen.cmusen.MusenError`) after publishing a failed run.

    ``ranks``: MPI ranks of LAMMPS, or CMUSEN's thread count. With
    ``settings.compression.engine = "musen"`` MUSEN's own folder (scene, job script,
    CMUSEN's outputs) is kept beside the run folder as ``OUT_DIR.musen``.
    """
    ranks = check_integer("ranks", ranks, 1)
    out_dir = Path(out_dir)
    if settings.compression.engine == "musen":
        from wrapper.run.musen.cmusen import run_musen

        return run_musen(out_dir.with_name(out_dir.name + ".musen"), agglomerate_dir, out_dir, settings,
                         direction, threads=ranks)
    from wrapper.run.lammps.compress import compress_lammps

    return compress_lammps(agglomerate_dir, out_dir, settings, direction, ranks=ranks, progress=progress)
