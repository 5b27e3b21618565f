"""Execute a rendered deck through the ``lammps`` Python module, in chunks.

The driver runs the deck's setup as written, then issues the run commands of the deck's
run section one by one: a first ``run CHUNK post no`` and ``run CHUNK pre no post no``
for each further chunk, exactly as the deck's own loop does for plain ``lmp``. (A chunked
run is not bit-identical to one long run: each chunk's setup recomputes forces, e.g. the
moving platen's velocity; so the deck chunks too.) Between chunks the driver reports the
progress (:mod:`wrapper.progress`) and, if asked, checks the breakage criterion for an early stop.

With MUSEN's breakage rule (``binder.breakage_rule = "musen"``) or MUSEN's rolling
resistance (``contact.rolling_model = "musen"``) each chunk is run in pieces of
``check_every`` steps (``run K pre no post no``: the same simulation as one ``run`` of
the chunk up to round-off, since every ``run`` restarts LAMMPS's sum of the elapsed time
that moves the platen). After each piece the driver checks MUSEN's shear criterion on
every intact bond (:mod:`wrapper.run.lammps.bond_rule`) and makes LAMMPS break those that meet
it on the next step, and takes from each sphere the spin MUSEN's rolling torque would
have taken in those steps (:mod:`wrapper.run.lammps.rolling`).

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
from wrapper.run.lammps.bond_rule import RULE_CSV, ShearRule, shear_ratio
from wrapper.errors import CoreShellError
from wrapper.progress import LineProgress, progress_mode
from wrapper.run.lammps.loader import new_lammps
from wrapper.run.lammps.rolling import MusenRolling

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
    check_every: int = 0  # steps between the driver's checks (MUSEN's rule, rolling); 0: none
    rolling_friction: float = 0.0  # MUSEN's rolling friction mu_r applied by the driver; 0: none

    @classmethod
    def from_meta(cls, meta: dict, *, max_deformation: float, early_stop: bool,
                  early_stop_margin: float) -> "RunPlan":
        """The plan of a rendered deck (``Deck.meta``) with the run's stopping rules."""
        return cls(steps=meta["steps"], sample_every=meta["sample_every"], chunk=meta["chunk"],
                   height=meta["height"], speed=meta["speed"], timestep=meta["timestep"],
                   max_deformation=max_deformation, early_stop=early_stop, early_stop_margin=early_stop_margin,
                   check_every=meta["check_every"], rolling_friction=meta["musen_rolling_friction"])


@dataclass(frozen=True)
class RunOutcome:
    steps_done: int
    stopped_early: bool
    wall_time: float  # s
    lammps_version: int
    breakage_detected_at: float | None  # deformation at the chunk that first saw breakage
    shear_breaks: int = 0  # bonds the driver broke by MUSEN's shear criterion
    shear_check_time: float = 0.0  # s spent in those checks
    rolling_time: float = 0.0  # s spent applying MUSEN's rolling torque


class ShearChecker:
    """MUSEN's shear criterion, applied by the driver between runs of a few steps."""

    def __init__(self, rule: ShearRule) -> None:
        self.rule = rule
        self.requested = np.zeros(len(rule), dtype=bool)
        self.seconds = 0.0

    def check(self, lmp) -> None:
        """Break (on LAMMPS's next step) every intact bond whose shear ratio reaches 1.

        Collective with MPI: every rank gathers the same data and issues the same commands.
        """
        t0 = time.perf_counter()
        n, data = lmp.gather_bonds()
        types = np.ctypeslib.as_array(data).reshape(-1, 3)[:n, 0] if n else np.empty(0, dtype=np.int64)
        intact = np.zeros(len(self.rule), dtype=bool)
        intact[types[types > 0] - 1] = True  # bond type k + 1 is bond k
        candidates = np.flatnonzero(intact & ~self.requested)
        if len(candidates):
            x = np.ctypeslib.as_array(lmp.gather_atoms("x", 1, 3)).reshape(-1, 3)
            quat = np.ctypeslib.as_array(lmp.gather_atoms("quat", 1, 4)).reshape(-1, 4)
            breaking = candidates[shear_ratio(self.rule, x, quat, candidates) >= 1.0]
            for k in breaking:
                lmp.command(self.rule.break_command(int(k)))
            self.requested[breaking] = True
        self.seconds += time.perf_counter() - t0


def _run_chunk(lmp, steps: int, first: bool, every: int, checks: list) -> None:
    """One chunk of the deck's run section, in pieces of ``every`` steps when there are
    ``checks`` (objects with ``check(lmp)``, called after each piece).

    Every ``run`` writes its thermo lines to the log; only the chunk's last piece is
    logged, so the log has the same shape (and size) as without the checks.
    """
    pieces = [steps] if not checks else [every] * (steps // every)
    if checks and steps % every:
        pieces.append(steps % every)
    for k, n in enumerate(pieces):
        last = k == len(pieces) - 1
        if len(pieces) > 1 and k == 0:
            lmp.command("log none")
        if len(pieces) > 1 and last:
            lmp.command(f"log {LOG_NAME} append")
        lmp.command(f"run {n} post no" if first else f"run {n} pre no post no")
        first = False
        for check in checks:
            check.check(lmp)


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
        checker = rolling = None
        if plan.check_every > 0 and (folder / RULE_CSV).is_file():
            checker = ShearChecker(ShearRule.read(folder))
        if plan.check_every > 0 and plan.rolling_friction > 0:
            rolling = MusenRolling(lmp, plan.rolling_friction, plan.check_every, plan.timestep)
        checks = [c for c in (checker, rolling) if c is not None]
        bar = _Progress(plan.max_deformation, progress, plan.early_stop) if rank == 0 else None
        done, stopped, detected = 0, False, None
        while done < plan.steps:
            _run_chunk(lmp, plan.chunk, done == 0, plan.check_every, checks)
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
        shear_breaks=0 if checker is None else int(checker.requested.sum()),
        shear_check_time=0.0 if checker is None else checker.seconds,
        rolling_time=0.0 if rolling is None else rolling.seconds,
    )
