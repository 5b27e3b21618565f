"""Execute a rendered deck through the ``lammps`` Python module, in chunks: the engine's *execute*.

The driver issues the deck's parts as the renderer handed them over (``wrapper.run.lammps.deck``),
never reading the deck's text: its ``setup``, then ``n_chunks`` times ``run CHUNK`` (``post
no``, and ``pre no`` after the first) each followed by the deck's ``check`` commands, then
its ``final`` commands, exactly as the deck's own loop does for plain ``lmp``. (A chunked
run is not bit-identical to one long run: each chunk's setup recomputes forces, e.g. the
moving platen's velocity; so the deck chunks too.) Between chunks it reports the progress
(:mod:`wrapper.progress`) and applies the test's stop rule: the compression's early stop
(the fragments, from the intact bonds) or the impact's (a variable the deck's check sets).

The same code runs in this process or, for ``--ranks N``, on every rank of
``mpiexec -n N python -m wrapper.run.lammps.worker``; every decision is taken from data all ranks
share (gathered bonds and radii), so the ranks stay in step.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from wrapper.analysis.fragments import fragment_labels, fragment_state
from wrapper.errors import CoreShellError
from wrapper.progress import LineProgress, progress_mode
from wrapper.run.folder import EngineError, log_tail
from wrapper.run.lammps.loader import new_lammps

LOG_NAME = "log.lammps"


class LammpsError(EngineError):
    """LAMMPS stopped with an error; ``log_tail`` holds the last lines of its log."""


@dataclass(frozen=True)
class Measure:
    """How far a run is, in the test's own measure: ``steps x timestep x rate / length``
    (deformation: the platen speed over the height; time [s]: 1 and 1), of ``total``; the
    progress shows it x ``scale`` in ``unit``."""

    label: str  # the progress line's name
    desc: str
    unit: str
    scale: float
    timestep: float  # s
    rate: float
    length: float
    total: float

    def at(self, steps: int) -> float:
        return steps * self.timestep * self.rate / self.length


@dataclass(frozen=True)
class RunPlan:
    """How the driver runs a written deck: the deck's parts as data (``plan.json`` of the
    run folder, what the MPI ranks read) and the test's stop rule.

    ``setup_chars``: the deck file's first characters that are its setup; ``chunk`` steps
    per run command, at most ``n_chunks`` of them, each followed by ``check``; ``final``
    after the last. Stop rules: ``early_stop_margin`` (not None: once the agglomerate counts
    as broken, stop when the measure has passed that point by the margin) and
    ``stop_variable`` (not empty: stop after the check that sets that variable of the deck
    above 0.5).
    """

    deck: str
    setup_chars: int
    chunk: int
    n_chunks: int
    measure: Measure
    check: str = ""
    final: str = ""
    early_stop_margin: float | None = None
    stop_variable: str = ""

    @property
    def steps(self) -> int:
        return self.n_chunks * self.chunk

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "RunPlan":
        return cls(**{**data, "measure": Measure(**data["measure"])})


@dataclass(frozen=True)
class RunOutcome:
    steps_done: int
    wall_time: float  # s
    lammps_version: int
    stopped_early: bool = False  # the stop rule ended the run before its last chunk
    breakage_detected_at: float | None = None  # the measure at the chunk that first saw breakage
    stopped_by_variable: bool = False  # the deck's stop variable was set


@contextlib.contextmanager
def working_directory(path: Path) -> Iterator[None]:
    previous = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(previous)


@contextlib.contextmanager
def lammps_session(folder: Path, error: type[LammpsError] = LammpsError) -> Iterator[Any]:
    """A LAMMPS instance working in ``folder`` (its log ``log.lammps`` there), closed at the
    end; an error of LAMMPS's own becomes ``error`` with the log's last lines."""
    with working_directory(folder):
        lmp = None
        try:
            lmp = new_lammps(LOG_NAME)
            yield lmp
        except CoreShellError:
            raise
        except Exception as exc:  # LAMMPS errors arrive as plain Exceptions
            if lmp is not None:
                with contextlib.suppress(Exception):
                    lmp.close()
                lmp = None
            raise error(f"LAMMPS failed: {exc}", log_tail(Path(folder) / LOG_NAME)) from None
        finally:
            if lmp is not None:
                lmp.close()


PROGRESS_INTERVAL = 30.0  # s between two progress lines without a terminal


class _Progress:
    """How far a run is: a tqdm bar, a line every 30 s, or nothing (wrapper.progress), in
    the plan's measure. ``bound``: the run may end before its total (a stop rule)."""

    def __init__(self, measure: Measure, progress: bool | str | None, bound: bool) -> None:
        self.mode = progress_mode(progress)
        self.scale = measure.scale
        self.bar = self.lines = None
        total, unit, desc = round(measure.total * measure.scale, 3), measure.unit, measure.desc
        if self.mode == "bar":
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit=unit, desc=desc, leave=False,
                            bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} " + unit + " [{elapsed}<{remaining}]")
        elif self.mode == "lines":
            self.lines = LineProgress(measure.label, total, f"{unit} {desc}", number="{:.1f}",
                                      interval=PROGRESS_INTERVAL, bound=bound)

    def update(self, done: float) -> None:
        if self.bar is not None:
            self.bar.update(round(done * self.scale, 3) - self.bar.n)
        elif self.lines is not None:
            self.lines.update(done * self.scale)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _intact_pairs(lmp) -> np.ndarray:
    n, data = lmp.gather_bonds()
    arr = np.ctypeslib.as_array(data).reshape(-1, 3)[:n] if n else np.empty((0, 3), dtype=np.int64)
    arr = arr[arr[:, 0] > 0]
    return arr[:, 1:].astype(np.int64) - 1


@dataclass
class _EarlyStop:
    """The compression's early stop: once the intact bonds leave the agglomerate broken
    (wrapper.analysis.fragments), stop ``margin`` (in the measure) past that chunk."""

    margin: float
    volumes: np.ndarray = field(repr=False)
    detected: float | None = None

    def done(self, lmp, at: float) -> bool:
        state = fragment_state(fragment_labels(len(self.volumes), _intact_pairs(lmp)), self.volumes)
        if state.broken and self.detected is None:
            self.detected = at
        return self.detected is not None and at >= self.detected + self.margin


def execute(folder: Path, setup: str, plan: RunPlan, progress: bool | str | None = None,
            error: type[LammpsError] = LammpsError) -> RunOutcome:
    """Run the deck whose ``setup`` and ``plan`` are given in ``folder`` (LAMMPS's relative
    output paths land there).

    Raises ``error`` (:class:`LammpsError`) with the log's last lines if LAMMPS fails.
    """
    folder = Path(folder)
    t0 = time.perf_counter()
    with lammps_session(folder, error) as lmp:
        rank = lmp.extract_setting("world_rank")
        version = lmp.version()
        lmp.commands_string(setup)
        early = None
        if plan.early_stop_margin is not None:
            radii = np.ctypeslib.as_array(lmp.gather_atoms("radius", 1, 1))
            early = _EarlyStop(plan.early_stop_margin, 4.0 / 3.0 * math.pi * np.asarray(radii, dtype=float) ** 3)
        bounded = early is not None or bool(plan.stop_variable)
        bar = _Progress(plan.measure, progress, bounded) if rank == 0 else None
        done, stopped, by_variable = 0, False, False
        while done < plan.steps:
            lmp.command(f"run {plan.chunk} post no" if done == 0 else f"run {plan.chunk} pre no post no")
            done += plan.chunk
            if plan.check:
                lmp.commands_string(plan.check)
            at = plan.measure.at(done)
            if bar is not None:
                bar.update(at)
            if early is not None and early.done(lmp, at):
                stopped = done < plan.steps
                break
            if plan.stop_variable and lmp.extract_variable(plan.stop_variable) > 0.5:
                stopped, by_variable = done < plan.steps, True
                break
        if bar is not None:
            bar.close()
        if plan.final:
            lmp.commands_string(plan.final)
    return RunOutcome(steps_done=done, wall_time=time.perf_counter() - t0, lammps_version=int(version),
                      stopped_early=stopped, breakage_detected_at=None if early is None else early.detected,
                      stopped_by_variable=by_variable)
