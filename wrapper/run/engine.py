"""One interface for every engine and every test, after ASE's file-I/O calculators.

An engine (``wrapper.run.lammps.engine``, ``wrapper.run.musen.engine``) turns one test of
one agglomerate into a :class:`Job` (its ``prepare``: every input rendered and checked,
nothing written), and the job takes the three steps: ``write`` its input into the run's
stage folder, ``execute`` it, ``read`` the engine's raw outputs into the run folder's
records. The run folder is the contract: :func:`run_test` builds it the same way for every
engine and test (``wrapper.run.folder``: in a stage, published by rename, a failed or
interrupted run published too), and the analysis reads any of them alike.

An engine module has ``TESTS`` (the tests it runs), ``run_files(test)`` (every file its run
folder may hold) and ``prepare(test, agg, settings, direction, out_dir=..., ranks=...,
progress=...)``.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any

from wrapper import __version__
from wrapper.deck.settings import SimulationSettings
from wrapper.errors import ParameterError
from wrapper.fileio import check_replaceable
from wrapper.identity import code_identity
from wrapper.microstructure.io import read_agglomerate
from wrapper.microstructure.parameters import check_integer
from wrapper.run.folder import agglomerate_record, build_run_folder

#: The engines by the name ``compression.engine`` gives them: the module behind each.
ENGINE_MODULES = {"lammps": "wrapper.run.lammps.engine", "musen": "wrapper.run.musen.engine"}


class Job(ABC):
    """One test of one agglomerate in one engine, rendered and checked."""

    #: The run.json fields known before the run (the test's numbers, the engine, units).
    record: dict[str, Any]
    #: The engine's log in the stage folder, if it keeps one there (a failed run's record
    #: gets its last lines).
    log_name: str | None = None

    @abstractmethod
    def write(self, stage: Path) -> None:
        """Write the engine's input into ``stage`` (the run folder being built)."""

    @abstractmethod
    def execute(self, stage: Path) -> dict[str, Any]:
        """Run it; return the run.json fields of the run (steps, times, how it stopped)."""

    @abstractmethod
    def read(self, stage: Path) -> dict[str, Any]:
        """Turn the engine's raw outputs into the run folder's records; return any more
        run.json fields."""


def engine(name: str):
    """The module of the engine ``name`` (imported on first use: LAMMPS is not loaded for
    MUSEN's runs, nor the other way round)."""
    if name not in ENGINE_MODULES:
        raise ParameterError(f"engine must be one of {', '.join(ENGINE_MODULES)}, got {name!r}")
    return importlib.import_module(ENGINE_MODULES[name])


def run_test(test: str, agglomerate_dir: str | Path, out_dir: str | Path, settings: SimulationSettings,
             direction: Any, *, ranks: int = 1, progress: bool | str | None = None, engine_name: str | None = None,
             **options: Any) -> dict[str, Any]:
    """Run ``test`` (``"compression"`` or ``"impact"``) of the agglomerate of
    ``agglomerate_dir`` in the engine ``engine_name`` (default: the one
    ``settings.compression.engine`` names); write ``out_dir``. ``options`` go to the
    engine's ``prepare``.

    Returns the record written to ``run.json``. Bad input raises
    :class:`~wrapper.errors.ParameterError` or :class:`~wrapper.errors.DataError` before
    anything is written; a run the engine aborts is published with ``status: failed`` and
    raises the engine's :class:`~wrapper.run.folder.EngineError`.
    """
    ranks = check_integer("ranks", ranks, 1)
    name = settings.compression.engine if engine_name is None else engine_name
    module = engine(name)
    if test not in module.TESTS:
        able = [n for n in ENGINE_MODULES if test in engine(n).TESTS]
        raise ParameterError(f"{test} runs in {' or '.join(able)} only (compression.engine = "
                             f"{' or '.join(repr(n) for n in able)}), not in {name}")
    out_dir = Path(out_dir)
    check_replaceable(out_dir, module.run_files(test))
    agglomerate_dir = Path(agglomerate_dir)
    agg = read_agglomerate(agglomerate_dir)
    job = module.prepare(test, agg, settings, direction, out_dir=out_dir, ranks=ranks, progress=progress, **options)
    record: dict[str, Any] = {
        "status": "running",
        **job.record,
        "agglomerate": agglomerate_record(agg, agglomerate_dir),
        "settings": settings.to_dict(),
        "coreshell_version": __version__,
        "model": code_identity(),  # which code made it (wrapper.identity)
    }

    def run(stage: Path) -> dict[str, Any]:
        fields = job.execute(stage)
        return {**fields, **job.read(stage)}

    return build_run_folder(out_dir, record, job.write, run, job.log_name)
