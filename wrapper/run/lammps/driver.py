"""Execute a rendered deck through the ``lammps`` Python module, in chunks.

The driver runs the deck's setup as written, then issues the run commands of the deck's
run section one by one: a first ``run CHUNK post no`` and ``run CHUNK pre no post no``
for each further chunk, exactly as the deck's own loop does for plain ``lmp``. (A chunked
run is not bit-identical to one long run: each chunk's setup recomputes forces, e.g. the
moving platen's velocity; so the deck chunks too.) Between chunks the driver reports the
progress (:mod:`wrapper.progress`) and, if asked, checks the breakage criterion for an early stop.

The same code runs in this process or, for ``--ranks N``, on every rank of
``mpiexec -n N python -m wrapper.run.lammps.worker``; every decision is taken from data all ranks
share (gathered bonds and radii), so the ranks stay in step.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from wrapper.analysis.fragments import fragment_labels, fragment_state
from wrapper.errors import CoreShellError
from wrapper.progress import LineProgress, progress_mode
from wrapper.run.lammps.loader import new_lammps

LOG_NAME = "log.lammps"


class LammpsError(CoreShellError, RuntimeError):
    """LAMMPS stopped with an error; ``log_tail`` holds the last lines of its log."""

    def __init__(self, message: str, log_tail: str = "") -> None:
        super().__init__(message)
        self.log_tail = log_tail


def log_tail(path: Path, lines: int = 25) -> str:
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return "".join(deque(fh, maxlen=lines))
    except OSError:
        return ""


@dataclass(frozen=True)
class RunPlan:
    """What the driver needs besides the deck (all from ``Deck.meta``)."""

    steps: int
    sample_every: int
    chunk: int
    height: float  # m
    speed: float  # m/s
    timestep: float  # s
    max_deformation: float
    early_stop: bool
    early_stop_margin: float

    @classmethod
    def from_meta(cls, meta: dict, *, max_deformation: float, early_stop: bool,
                  early_stop_margin: float) -> "RunPlan":
        """The plan of a rendered deck (``Deck.meta``) with the run's stopping rules."""
        return cls(steps=meta["steps"], sample_every=meta["sample_every"], chunk=meta["chunk"],
                   height=meta["height"], speed=meta["speed"], timestep=meta["timestep"],
                   max_deformation=max_deformation, early_stop=early_stop, early_stop_margin=early_stop_margin)


@dataclass(frozen=True)
class RunOutcome:
    steps_done: int
    stopped_early: bool
    wall_time: float  # s
    lammps_version: int
    breakage_detected_at: float | None  # deformation at the chunk that first saw breakage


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
    """How far a run is: a tqdm bar, a line every 30 s, or nothing (wrapper.progress).

    ``total`` and the updates in the run's own measure (deformation, or time in s), shown
    x ``scale`` in ``unit`` (``%`` of deformation, or ``us``)."""

    def __init__(self, total: float, progress: bool | str | None, early_stop: bool, *,
                 label: str = "compress", desc: str = "deformation", unit: str = "%", scale: float = 100.0) -> None:
        self.mode = progress_mode(progress)
        self.scale = scale
        self.bar = self.lines = None
        if self.mode == "bar":
            from tqdm import tqdm

            self.bar = tqdm(total=round(total * scale, 3), unit=unit, desc=desc, leave=False,
                            bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} " + unit + " [{elapsed}<{remaining}]")
        elif self.mode == "lines":
            self.lines = LineProgress(label, round(total * scale, 3), f"{unit} {desc}", number="{:.1f}",
                                      interval=PROGRESS_INTERVAL, bound=early_stop)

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


def execute(folder: Path, setup_text: str, plan: RunPlan, progress: bool | str | None = None) -> RunOutcome:
    """Run the deck in ``folder`` (LAMMPS's relative output paths land there).

    Raises :class:`LammpsError` with the log's last lines if LAMMPS fails.
    """
    folder = Path(folder)
    t0 = time.perf_counter()
    with lammps_session(folder) as lmp:
        rank = lmp.extract_setting("world_rank")
        version = lmp.version()
        lmp.commands_string(setup_text)
        volumes = None
        if plan.early_stop:
            radii = np.ctypeslib.as_array(lmp.gather_atoms("radius", 1, 1))
            volumes = 4.0 / 3.0 * math.pi * np.asarray(radii, dtype=float) ** 3
        bar = _Progress(plan.max_deformation, progress, plan.early_stop) if rank == 0 else None
        done, stopped, detected = 0, False, None
        while done < plan.steps:
            lmp.command(f"run {plan.chunk} post no" if done == 0 else f"run {plan.chunk} pre no post no")
            done += plan.chunk
            deformation = done * plan.timestep * plan.speed / plan.height
            if bar is not None:
                bar.update(deformation)
            if plan.early_stop and volumes is not None:
                state = fragment_state(fragment_labels(len(volumes), _intact_pairs(lmp)), volumes)
                if state.broken and detected is None:
                    detected = deformation
                if detected is not None and deformation >= detected + plan.early_stop_margin:
                    stopped = done < plan.steps
                    break
        if bar is not None:
            bar.close()
    return RunOutcome(
        steps_done=done,
        stopped_early=stopped,
        wall_time=time.perf_counter() - t0,
        lammps_version=int(version),
        breakage_detected_at=detected,
    )
