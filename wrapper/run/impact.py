"""One impact, from an agglomerate folder to a run folder (the LAMMPS engine).

``impact(AGGDIR, RUNDIR, settings, direction)``: the agglomerate, turned so that
``direction`` (its own frame) points at a fixed plane target, hits it at
``settings.impact.velocity``; the test ``impact`` of ``wrapper.run.engine``, run folder in
:mod:`wrapper.run.lammps.engine`. MUSEN's CMUSEN is not driven for impacts
(``compression.engine = "musen"`` is refused).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from wrapper.deck.settings import SimulationSettings
from wrapper.run.engine import run_test


def impact(agglomerate_dir: str | Path, out_dir: str | Path, settings: SimulationSettings = SimulationSettings(),
           direction: Any = (0.0, 0.0, -1.0), *, progress: bool | str | None = None,
           checkpoint_every: int | None = None) -> dict[str, Any]:
    """Throw the agglomerate of ``agglomerate_dir`` at the target; write ``out_dir``.

    Returns the record written to ``run.json`` (``stop_reason``: ``settled`` or
    ``max_time``). Raises :class:`~wrapper.errors.ParameterError` or
    :class:`~wrapper.errors.DataError` before anything is written, and
    :class:`~wrapper.run.lammps.engine.ImpactError` after publishing a failed run.
    ``checkpoint_every``: as :func:`wrapper.run.compress.compress`.
    """
    from wrapper.run.compress import checkpoint_option

    return run_test("impact", agglomerate_dir, out_dir, settings, direction, progress=progress,
                    **checkpoint_option(settings, checkpoint_every))
