"""Execute a rendered deck through the ``lammps`` Python module, in chunks: the engine's *execute*.

The driver issues the deck's parts as the renderer handed them over (``wrapper.run.lammps.deck``),
never reading the deck's text: its ``setup``, then ``n_chunks`` times ``run CHUNK`` (``post
no``, and ``pre no`` after the first) each followed by the deck's ``check`` commands, then
its ``final`` commands, exactly as the deck's own loop does for plain ``lmp``. (A chunked
run is not bit-identical to one long run: each chunk's setup recomputes forces, e.g. the
moving platen's velocity; so the deck chunks too.) Between chunks it reports the progress
(:mod:`wrapper.progress`) and applies the test's stop rule: the compression's early stop
(the fragments, from the intact bonds) or the impact's (a variable the deck's check sets).
With checkpoints (``Checkpoints``) it writes one at the first chunk boundary at or after
every N steps, and a resumed run starts from one (``wrapper.run.lammps.checkpoint``: the
resumed run is the run that never stopped, to the bit).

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
    above 0.5). ``state_variables``: the deck's variables that its check keeps from one
    chunk to the next (what a checkpoint records of it).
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
    state_variables: tuple[str, ...] = ()

    @property
    def steps(self) -> int:
        return self.n_chunks * self.chunk

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "RunPlan":
        return cls(**{**data, "measure": Measure(**data["measure"]),
                      "state_variables": tuple(data.get("state_variables", ()))})


@dataclass(frozen=True)
class RunOutcome:
    steps_done: int
    wall_time: float  # s
    lammps_version: int
    stopped_early: bool = False  # the stop rule ended the run before its last chunk
    breakage_detected_at: float | None = None  # the measure at the chunk that first saw breakage
    stopped_by_variable: bool = False  # the deck's stop variable was set
    resumed_from: int | None = None  # the checkpoint's step a resumed run started from
    resumed_exactly: bool | None = None  # it continued the run to the bit (see checkpoint)


@dataclass(frozen=True)
class Checkpoints:
    """The checkpoints of a run: ``every`` steps (0: none); ``resume``: the checkpoint a
    resumed run starts from and ``resume_setup``, the deck's setup continued from its
    restart file (``templates/``: ``resume``)."""

    every: int = 0
    resume: Any = None  # wrapper.run.lammps.checkpoint.Checkpoint
    resume_setup: str = ""


@contextlib.contextmanager
def working_directory(path: Path) -> Iterator[None]:
    previous = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(previous)


@contextlib.contextmanager
def lammps_session(folder: Path, error: type[LammpsError] = LammpsError, append_log: bool = False) -> Iterator[Any]:
    """A LAMMPS instance working in ``folder`` (its log ``log.lammps`` there, continued
    with ``append_log``), closed at the end; an error of LAMMPS's own becomes ``error``
    with the log's last lines."""
    with working_directory(folder):
        lmp = None
        try:
            if append_log:
                lmp = new_lammps("none")
                lmp.command(f"log {LOG_NAME} append")
            else:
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
    #: the intact bonds at the last check and whether they left it broken (the labelling,
    #: not the gathering, is the cost of a check: a chunk whose bonds are the last one's
    #: is not labelled again)
    _pairs: np.ndarray | None = field(default=None, repr=False)
    _broken: bool = False

    def done(self, lmp, at: float) -> bool:
        if self.detected is None:  # (once detected, only the measure matters)
            pairs = _intact_pairs(lmp)
            if self._pairs is None or not np.array_equal(pairs, self._pairs):
                self._pairs = pairs
                self._broken = fragment_state(fragment_labels(len(self.volumes), pairs), self.volumes).broken
            if self._broken:
                self.detected = at
        return self.detected is not None and at >= self.detected + self.margin


def execute(folder: Path, setup: str, plan: RunPlan, progress: bool | str | None = None,
            error: type[LammpsError] = LammpsError, checkpoints: Checkpoints | None = None) -> RunOutcome:
    """Run the deck whose ``setup`` and ``plan`` are given in ``folder`` (LAMMPS's relative
    output paths land there); ``checkpoints``: write them, or continue from one.

    Raises ``error`` (:class:`LammpsError`) with the log's last lines if LAMMPS fails.
    """
    checkpoints = checkpoints or Checkpoints()
    outcome = _execute(Path(folder), setup, plan, progress, error, checkpoints, exact=True)
    if outcome is None:  # a bond broke in the exact setup (rare: wrapper.run.lammps.checkpoint): to round-off
        outcome = _execute(Path(folder), setup, plan, progress, error, checkpoints, exact=False)
    return outcome


def _execute(folder: Path, setup: str, plan: RunPlan, progress: bool | str | None, error: type[LammpsError],
             checkpoints: Checkpoints, exact: bool) -> RunOutcome | None:
    from wrapper.run.lammps import checkpoint

    t0 = time.perf_counter()
    resume = checkpoints.resume
    if resume is not None:
        checkpoint.cut_outputs(folder, resume)  # before LAMMPS opens them to append
    with lammps_session(folder, error, append_log=resume is not None) as lmp:
        rank = lmp.extract_setting("world_rank")
        version = lmp.version()
        early = None
        if plan.early_stop_margin is not None:
            early = _EarlyStop(plan.early_stop_margin, np.empty(0))
        writer = None
        if resume is None:
            lmp.commands_string(setup)
            if checkpoints.every > 0:
                writer = checkpoint.Writer(folder, checkpoints.every, checkpoint.Capture(lmp))
            done, first = 0, True
        else:
            lmp.commands_string(checkpoints.resume_setup)
            arrays = resume.arrays(folder)
            if checkpoints.every > 0:  # (the setup's build: the last build's positions, or LAMMPS's own)
                capture = checkpoint.Capture(lmp, arrays["xb"] if exact else None)
                writer = checkpoint.Writer(folder, checkpoints.every, capture, resume)
            if not checkpoint.continue_from(lmp, folder, resume, arrays, exact):
                return None
            checkpoint.restore_variables(lmp, resume.variables)
            done, first = resume.step, False
            if early is not None:
                early.detected = resume.detected
        if early is not None:
            radii = np.ctypeslib.as_array(lmp.gather_atoms("radius", 1, 1))
            early.volumes = 4.0 / 3.0 * math.pi * np.asarray(radii, dtype=float) ** 3
        bounded = early is not None or bool(plan.stop_variable)
        bar = _Progress(plan.measure, progress, bounded) if rank == 0 else None
        stopped, by_variable = False, False
        held = checkpoint.signals_after_the_run if writer is not None else contextlib.nullcontext
        while done < plan.steps:
            with held():  # (the stop signals come between two runs, as without checkpoints)
                lmp.command(f"run {plan.chunk} post no" if first else f"run {plan.chunk} pre no post no")
            first = False
            before, done = done, done + plan.chunk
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
            if writer is not None and done < plan.steps and writer.due(before, done):
                writer.write(lmp, done, None if early is None else early.detected,
                             checkpoint.state_variables(lmp, plan.state_variables))
        if bar is not None:
            bar.close()
        if plan.final:
            lmp.commands_string(plan.final)
    return RunOutcome(steps_done=done, wall_time=time.perf_counter() - t0, lammps_version=int(version),
                      stopped_early=stopped, breakage_detected_at=None if early is None else early.detected,
                      stopped_by_variable=by_variable, resumed_from=None if resume is None else resume.step,
                      resumed_exactly=None if resume is None else exact)
