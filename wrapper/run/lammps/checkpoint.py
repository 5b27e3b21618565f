"""Checkpoints of a LAMMPS run, and a killed run continued from its last one, to the bit.

``coreshell compress --checkpoint-every N`` (and ``impact``): at the first chunk boundary
at or after every N steps the driver writes a checkpoint into the run folder (its stage
while it runs); ``--resume RUN_FOLDER`` continues the run from the last one
(``wrapper.run.resume``). A checkpoint is

``checkpoint.K.restart``  LAMMPS's restart file (``write_restart ... noinit``, between two
                          chunks: the spheres, bonds, the compiled models' coefficients
                          and state, time; K = 1 or 2)
``checkpoint.K.npz``      what a restart file lacks (by atom id): the forces and torques of
                          that step and where every sphere was at the last neighbour-list
                          build
``checkpoint.json``       the commit: which K, the step, LAMMPS's next sort step, the size
                          of every raw output file then, the driver's own state (the early
                          stop's breakage point, the impact check's variables)

The two files of K are written while ``checkpoint.json`` still names the other K, then
``checkpoint.json`` is replaced (a rename) and the other K's files are removed: a kill at
any moment leaves one complete checkpoint named by ``checkpoint.json``.

Why the extra arrays. LAMMPS's setup (the first ``run`` after ``read_restart``) builds
the neighbour lists from the positions it has; the run that never stopped still uses the
lists of its last build, some hundred steps before (``neigh_modify check yes``). The
contact forces are summed over a list in its order, so other lists give other last bits,
and MUSEN's model (its sign-switching rolling and sliding friction) grows them to a
different curve within a few hundred steps. A resumed run therefore puts the spheres
where they were at the last build for its setup (so it builds that very list, with the
same reference positions for the next build and no sort of the atoms), then puts them
back and gives the forces and torques of the checkpoint's step (the setup's own forces
were those of the other positions; the compiled pair and walls replay theirs, the bond
recomputes), restores LAMMPS's next sort step, and goes on: the resumed run is the run
that never stopped, to the bit. The positions of the last build are kept by the driver
(:class:`Capture`: a ``fix external`` of an empty group, which adds no force, whose
callback copies the positions in every step in which LAMMPS's count of builds grew); the
deck is the same with checkpoints or without. Should a bond break in that setup (the
bonds are evaluated at the other positions; it never happened in the tests), the run is
continued instead with LAMMPS's own setup, to round-off only, and its record says so
(``exact: false``).

The raw files (``force.txt``, ``energy.txt``, ...) are cut back to their size at the
checkpoint before the resumed LAMMPS opens them (in append mode) and again after its
setup (which prints the checkpoint's step once more).
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import signal
import threading
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from wrapper.errors import DataError
from wrapper.fileio import json_text, write_text_atomic

CHECKPOINT_JSON = "checkpoint.json"
SLOTS = (1, 2)
#: The raw files a deck appends to while it runs (cut back to a checkpoint on resuming).
APPENDED = ("force.txt", "impact.txt", "energy.txt", "broken_bonds.txt", "spheres.dump", "bonds.dump")
#: The driver's fix (and its empty group) that sees every step's positions.
CAPTURE_FIX = "ck_capture"
#: A sort bin larger than any agglomerate: LAMMPS's setup then sorts nothing.
_NO_SORT_BIN = 1.0e6  # m


def restart_name(slot: int) -> str:
    return f"checkpoint.{int(slot)}.restart"


def arrays_name(slot: int) -> str:
    return f"checkpoint.{int(slot)}.npz"


#: Every file a checkpoint may leave in a run folder.
CHECKPOINT_FILES = frozenset({CHECKPOINT_JSON, *(restart_name(s) for s in SLOTS), *(arrays_name(s) for s in SLOTS)})


@dataclass(frozen=True)
class Checkpoint:
    """What ``checkpoint.json`` holds: the restart file's slot, its step, LAMMPS's next
    sort step then, the raw files' sizes [bytes] then, the driver's state (``detected``:
    the early stop's breakage point in the measure; ``variables``: the deck check's)."""

    step: int
    slot: int
    nextsort: int
    sizes: dict[str, int]
    detected: float | None = None
    variables: dict[str, float] = field(default_factory=dict)
    every: int = 0

    @classmethod
    def read(cls, folder: Path) -> "Checkpoint | None":
        """The committed checkpoint of ``folder`` (None: none); a corrupt one, or one whose
        files are missing, raises :class:`~wrapper.errors.DataError`."""
        path = Path(folder) / CHECKPOINT_JSON
        if not path.is_file():
            return None
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            ck = cls(step=int(data["step"]), slot=int(data["slot"]), nextsort=int(data["nextsort"]),
                     sizes={str(k): int(v) for k, v in data["sizes"].items()},
                     detected=None if data.get("detected") is None else float(data["detected"]),
                     variables={str(k): float(v) for k, v in data.get("variables", {}).items()},
                     every=int(data.get("every", 0)))
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise DataError(f"{path} is corrupt ({type(exc).__name__}: {exc})") from None
        if ck.slot not in SLOTS or ck.step <= 0:
            raise DataError(f"{path} is corrupt: slot {ck.slot}, step {ck.step}")
        for name in (restart_name(ck.slot), arrays_name(ck.slot)):
            if not (Path(folder) / name).is_file():
                raise DataError(f"{path} names {name}, which is missing")
        return ck

    def arrays(self, folder: Path) -> dict[str, np.ndarray]:
        """The forces, torques and last-build positions of the checkpoint (by atom id)."""
        path = Path(folder) / arrays_name(self.slot)
        try:
            with np.load(path) as data:
                return {k: np.array(data[k], dtype=float) for k in ("f", "torque", "xb")}
        except (OSError, ValueError, KeyError) as exc:
            raise DataError(f"{path} is corrupt ({exc})") from None


def remove_checkpoints(folder: Path) -> None:
    """Remove every checkpoint file of ``folder`` (a run that finished needs none)."""
    for name in CHECKPOINT_FILES:
        try:
            (Path(folder) / name).unlink()
        except FileNotFoundError:
            pass


def cut_outputs(folder: Path, ck: Checkpoint) -> None:
    """Cut every raw output file back to its size at ``ck`` (a file the checkpoint did not
    know of yet is emptied: it was begun after it)."""
    for name in APPENDED:
        path = Path(folder) / name
        if path.exists():
            size = ck.sizes.get(name, 0)
            if path.stat().st_size < size:
                raise DataError(f"{path} is shorter ({path.stat().st_size} bytes) than at the checkpoint of step "
                                f"{ck.step} ({size} bytes)")
            os.truncate(path, size)
        elif ck.sizes.get(name, 0) > 0:
            raise DataError(f"{path} is missing (it had {ck.sizes[name]} bytes at the checkpoint of step {ck.step})")


def _gather(lmp, name: str) -> np.ndarray:
    """A per-atom vector of 3 values of every atom, by atom id ((n, 3), float)."""
    return np.array(lmp.gather_atoms(name, 1, 3), dtype=float).reshape(-1, 3)


def _scatter(lmp, name: str, values: np.ndarray) -> None:
    flat = np.ascontiguousarray(values, dtype=float).ravel()
    lmp.scatter_atoms(name, 1, 3, (ctypes.c_double * len(flat))(*flat))


def _set_nextsort(lmp, step: int) -> None:
    """Set LAMMPS's next atom-sort step (``atom->nextsort``, through the pointer the C
    library's ``lammps_extract_global`` gives)."""
    lib = lmp.lib
    lib.lammps_extract_global.restype = ctypes.c_void_p
    pointer = lib.lammps_extract_global(lmp.lmp, b"nextsort")
    if not pointer:
        raise DataError("this LAMMPS does not give its next sort step: a run cannot be resumed")
    ctypes.cast(pointer, ctypes.POINTER(ctypes.c_int64))[0] = int(step)
    if int(lmp.extract_global("nextsort")) != int(step):
        raise DataError("LAMMPS's next sort step could not be set: a run cannot be resumed")


def _intact(lmp) -> int:
    n, data = lmp.gather_bonds()
    if not n:
        return 0
    return int((np.ctypeslib.as_array(data).reshape(-1, 3)[:n, 0] > 0).sum())


class Capture:
    """The positions of every sphere at LAMMPS's last neighbour-list build, by atom id.

    Made after the deck's setup commands and before the first run: ``positions`` are
    then those of the setup's build (the data file's, or for a resumed run the
    checkpoint's last build, ``last_build``). A ``fix external`` of an empty group (it adds
    no force to any atom) calls back in every step, after the forces; when LAMMPS's count
    of builds (``nbuild``, reset by a setup) has grown, it copies the positions: those of
    the build of that step. One rank only (checkpoints need one)."""

    def __init__(self, lmp, last_build: np.ndarray | None = None) -> None:
        self.positions = _gather(lmp, "x") if last_build is None else np.array(last_build, dtype=float)
        self.builds = 0.0
        self.error: BaseException | None = None
        lmp.command(f"group {CAPTURE_FIX} empty")
        lmp.command(f"fix {CAPTURE_FIX} {CAPTURE_FIX} external pf/callback 1 1")
        handle, get = lmp.lmp, lmp.lib.lammps_get_thermo
        get.restype = ctypes.c_double

        def keep(caller, step, nlocal, tag, x, f):  # (as plain as can be: it runs every step)
            try:
                builds = get(handle, b"nbuild")
                if builds != self.builds:
                    self.builds = builds
                    ids = np.ctypeslib.as_array(tag, shape=(nlocal,))
                    here = np.empty((nlocal, 3))
                    here[ids - 1] = np.ctypeslib.as_array(x[0], shape=(nlocal, 3))
                    self.positions = here
            except BaseException as exc:  # (a callback cannot raise into LAMMPS)
                self.error = exc

        self._callback = lmp.FIX_EXTERNAL_CALLBACK_FUNC(keep)
        lmp.callback[CAPTURE_FIX] = {"function": self._callback, "caller": None}
        lmp.lib.lammps_set_fix_external_callback(handle, CAPTURE_FIX.encode(), self._callback, None)

    def last_build(self) -> np.ndarray:
        if self.error is not None:
            raise DataError(f"the positions of the last neighbour-list build were not kept ({self.error!r})")
        return self.positions


@contextlib.contextmanager
def signals_after_the_run() -> Iterator[None]:
    """Hold the stop signals' Python handlers (SIGINT, SIGTERM, SIGHUP) back until the body
    (a ``run`` command) returns, then give them the first signal that came.

    LAMMPS runs in C, so Python's handlers run only once a ``run`` command returns; with a
    :class:`Capture` Python code runs in every step, and a handler that raised there would
    be lost (a callback cannot raise into LAMMPS). Main thread only (the others get no
    signals)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    from wrapper.signals import STOP_SIGNALS

    caught: list[int] = []
    held = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    held = {s: h for s, h in held.items() if callable(h)}
    for s in held:
        signal.signal(s, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        for s, handler in held.items():
            signal.signal(s, handler)
        if caught:
            signal.raise_signal(caught[0])


class Writer:
    """Writes the checkpoints of one run into ``folder`` (see the module docstring);
    ``capture``: the run's :class:`Capture`."""

    def __init__(self, folder: Path, every: int, capture: Capture, resumed: Checkpoint | None = None) -> None:
        self.folder, self.every, self.capture = Path(folder), int(every), capture
        self.slot = resumed.slot if resumed is not None else 0

    def due(self, before: int, done: int) -> bool:
        return self.every > 0 and done // self.every > before // self.every

    def write(self, lmp, done: int, detected: float | None, variables: dict[str, float]) -> Checkpoint:
        slot = SLOTS[1] if self.slot == SLOTS[0] else SLOTS[0]
        lmp.command(f"write_restart {restart_name(slot)} noinit")
        with open(self.folder / arrays_name(slot), "wb") as fh:
            np.savez(fh, f=_gather(lmp, "f"), torque=_gather(lmp, "torque"), xb=self.capture.last_build())
        sizes = {name: (self.folder / name).stat().st_size for name in APPENDED if (self.folder / name).exists()}
        ck = Checkpoint(step=int(done), slot=slot, nextsort=int(lmp.extract_global("nextsort")), sizes=sizes,
                        detected=detected, variables=dict(variables), every=self.every)
        write_text_atomic(self.folder / CHECKPOINT_JSON, json_text(asdict(ck)))
        if self.slot:
            for name in (restart_name(self.slot), arrays_name(self.slot)):
                (self.folder / name).unlink(missing_ok=True)
        self.slot = slot
        return ck


def continue_from(lmp, folder: Path, ck: Checkpoint, arrays: dict[str, np.ndarray], exact: bool = True) -> bool:
    """After the resumed deck's setup commands (``read_restart``): its setup (``run 0``)
    as described in the module docstring, the raw files cut back again; ``arrays``: the
    checkpoint's (:meth:`Checkpoint.arrays`). ``exact`` False: LAMMPS's own setup at the
    checkpoint's positions (to round-off).

    Returns False where a bond broke in the exact setup: the instance is spoilt (start
    another with ``exact`` False)."""
    here = _gather(lmp, "x")
    if arrays["xb"].shape != here.shape or arrays["f"].shape != here.shape:
        raise DataError(f"{Path(folder) / arrays_name(ck.slot)} holds {len(arrays['xb'])} spheres, the restart file "
                        f"{len(here)}")
    sortfreq = int(lmp.extract_global("sortfreq"))
    if exact:
        intact = _intact(lmp)
        if sortfreq > 0:
            lmp.command(f"atom_modify sort {sortfreq} {_NO_SORT_BIN!r}")
        _scatter(lmp, "x", arrays["xb"])
    with signals_after_the_run():
        lmp.command("run 0 post no")
    if exact:
        if _intact(lmp) != intact:
            return False
        _scatter(lmp, "x", here)
        _scatter(lmp, "f", arrays["f"])
        _scatter(lmp, "torque", arrays["torque"])
        if sortfreq > 0:
            lmp.command(f"atom_modify sort {sortfreq} 0.0")
        _set_nextsort(lmp, ck.nextsort)
    cut_outputs(folder, ck)
    return True


def state_variables(lmp, names: tuple[str, ...]) -> dict[str, float]:
    """The values of the deck's equal-style variables ``names`` (the check's state)."""
    return {name: float(lmp.extract_variable(name)) for name in names}


def restore_variables(lmp, values: dict[str, Any]) -> None:
    from wrapper.fileio import fmt

    for name, value in values.items():
        lmp.command(f"variable {name} equal {fmt(float(value))}")
