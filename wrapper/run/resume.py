"""Continue a killed or stopped run from its last checkpoint (``coreshell compress --resume``).

A LAMMPS run with checkpoints (``checkpoint_every``, ``wrapper.run.lammps.checkpoint``)
that did not finish keeps its last one in one of two places: a run killed outright
(SIGKILL, a crash, a power cut) in its stage beside the run folder (``.RUN.xxxxxxxx.tmp``,
``run.json`` status ``running``, its builder gone); a run stopped by a signal (SIGINT,
SIGTERM) or failed in the run folder itself (status ``interrupted`` or ``failed``).
:func:`resume` takes the later of them, checks that it is the run these inputs make (the
same code: ``model`` of ``run.json`` is :func:`wrapper.identity.code_identity`; the same
settings, direction and agglomerate: the deck, data file and plan rendered again are the
folder's, byte for byte), takes the folder over and continues the run from the
checkpoint: the finished folder is that of the run that never stopped (the same files and
curves, to the bit), with ``resumed_from`` in ``run.json`` saying from which step.

Without inputs of its own (``settings``, ``direction``, ``agglomerate_dir`` None) the
run's recorded ones are used; given, they must be the recorded ones. Anything that does
not fit raises :class:`~wrapper.errors.ParameterError` (or
:class:`~wrapper.errors.DataError` for a corrupt checkpoint) before anything changes.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np

from wrapper import __version__
from wrapper.deck.records import settings_from_record
from wrapper.deck.settings import SimulationSettings, unit_direction
from wrapper.errors import ParameterError
from wrapper.fileio import check_replaceable, json_text, new_stage, write_text_atomic
from wrapper.identity import code_identity
from wrapper.microstructure.io import read_agglomerate
from wrapper.run.folder import (RUN_JSON, _stage_owner_gone, agglomerate_record, build_run_folder, dead_stages,
                                 read_run_json, running_record)
from wrapper.run.lammps.checkpoint import Checkpoint

#: The name each test's command has (for the messages).
COMMANDS = {"compression": "compress", "impact": "impact"}


@dataclasses.dataclass(frozen=True)
class Resumable:
    """A folder holding a run's last checkpoint: ``stage`` True for the stage of a killed
    run, False for the run folder itself."""

    folder: Path
    record: dict[str, Any]
    checkpoint: Checkpoint
    stage: bool


def find_resumable(run_dir: str | Path) -> Resumable:
    """The latest checkpoint of the run ``run_dir`` (a stage of it whose builder was
    killed, or the folder itself if it did not finish), else ParameterError."""
    run_dir = Path(run_dir)
    found: list[Resumable] = []
    for stage in dead_stages(run_dir):
        ck = Checkpoint.read(stage)
        record = read_run_json(stage)
        if ck is not None and record is not None:
            found.append(Resumable(stage, record, ck, True))
    if run_dir.is_dir():
        record = read_run_json(run_dir)
        if record is None:
            if not found:
                raise ParameterError(f"{run_dir / RUN_JSON} is missing: not a run folder")
        elif record.get("status") == "ok":
            if not found:
                raise ParameterError(f"{run_dir} finished (status ok): there is nothing to resume")
        elif record.get("status") == "running" and not _stage_owner_gone(run_dir):
            raise ParameterError(f"{run_dir} is being resumed by a running process (run.json: status running)")
        else:
            ck = Checkpoint.read(run_dir)
            if ck is not None:
                found.append(Resumable(run_dir, record, ck, False))
    elif not found:
        raise ParameterError(f"{run_dir} does not exist, nor does a stage of a killed run beside it")
    if not found:
        raise ParameterError(f"{run_dir}: no checkpoint to resume from (the run kept none: give "
                             f"--checkpoint-every N to a run to keep them)")
    return max(found, key=lambda r: (r.checkpoint.step, r.stage))


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """The keys (``section.key``) where two settings mappings differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for key in sorted(set(a) | set(b)):
            out += _differences(a.get(key), b.get(key), f"{prefix}{key}.")
        return out
    return [] if a == b else [prefix.rstrip(".")]


def _take_over(run_dir: Path, record: dict[str, Any]) -> Path:
    """Move the unfinished run folder ``run_dir`` into a stage beside it (its run.json first
    marked ``running`` by this process, so that a kill from here on leaves a stage the
    next --resume finds); return the stage."""
    write_text_atomic(run_dir / RUN_JSON, running_record(record))
    stage = new_stage(run_dir)  # a free name beside it, taken by the folder itself
    os.rmdir(stage)
    os.rename(run_dir, stage)
    return stage


def resume(run_dir: str | Path, *, test: str = "compression", agglomerate_dir: str | Path | None = None,
           settings: SimulationSettings | None = None, direction: Any = None, checkpoint_every: int | None = None,
           progress: bool | str | None = None) -> dict[str, Any]:
    """Continue the run ``run_dir`` of ``test`` from its last checkpoint (module
    docstring); returns the record written to its ``run.json``.

    ``checkpoint_every``: the interval of the checkpoints from here on (default: the run's
    own). Raises ParameterError or DataError before anything changes, the engine's error
    after publishing a failed run (as :func:`wrapper.run.engine.run_test`)."""
    from wrapper.run.engine import engine

    run_dir = Path(run_dir)
    found = find_resumable(run_dir)
    record, ck = found.record, found.checkpoint
    recorded_test = record.get("test", "compression")
    if recorded_test != test:
        article = "an" if recorded_test[:1] in "aeiou" else "a"
        raise ParameterError(f"{run_dir} holds {article} {recorded_test} run: resume it with coreshell "
                             f"{COMMANDS.get(recorded_test, recorded_test)} --resume")
    if record.get("model") != code_identity():
        raise ParameterError(f"{run_dir} was made by other code (its model identity in run.json is not this code's): "
                             f"a resumed run would be two models' run; run it again instead")
    recorded = settings_from_record(record["settings"])
    if settings is not None and settings.to_dict() != recorded.to_dict():
        differ = _differences(settings.to_dict(), recorded.to_dict())
        raise ParameterError(f"the settings differ from those of the run in {run_dir} ({', '.join(differ[:4])}): "
                             f"resume it with its own (give no settings with --resume)")
    settings = recorded
    recorded_direction = np.asarray(record["deck"]["direction"], dtype=float)
    if direction is not None and not np.array_equal(unit_direction(direction), recorded_direction):
        raise ParameterError(f"the direction differs from that of the run in {run_dir} "
                             f"({' '.join(f'{v:g}' for v in recorded_direction)})")
    agg_dir = Path(agglomerate_dir if agglomerate_dir is not None else record["agglomerate"]["folder"])
    agg = read_agglomerate(agg_dir)
    known = {k: v for k, v in record["agglomerate"].items() if k != "folder"}
    if {k: v for k, v in agglomerate_record(agg, agg_dir).items() if k != "folder"} != known:
        raise ParameterError(f"the agglomerate {agg_dir} is not the one the run in {run_dir} compressed "
                             f"(seed, parameters or size differ)")
    every = checkpoint_every if checkpoint_every is not None else (record.get("checkpoint_every") or ck.every)
    module = engine(settings.compression.engine)
    if found.stage:
        check_replaceable(run_dir, module.run_files(test))  # replaced when the resumed run is published
    job = module.prepare(test, agg, settings, recorded_direction, out_dir=run_dir, progress=progress,
                         checkpoint_every=every, resume=ck, resumed_from=record.get("resumed_from") or [])
    folder = found.folder
    plan_text = json_text(dataclasses.asdict(job.plan))
    for name, text in ((job.deck.name, job.deck.text), ("agglomerate.data", job.deck.data), ("plan.json", plan_text)):
        path = folder / name
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            raise ParameterError(f"{folder / name} is not what these settings and this agglomerate make: the run in "
                                 f"{run_dir} cannot be continued with them")
    new_record: dict[str, Any] = {
        "status": "running",
        **job.record,
        "agglomerate": agglomerate_record(agg, agg_dir),
        "settings": settings.to_dict(),
        "coreshell_version": __version__,
        "model": code_identity(),
    }
    stage = folder if found.stage else _take_over(folder, record)

    def run(stage: Path) -> dict[str, Any]:
        fields = job.execute(stage)
        return {**fields, **job.read(stage)}

    return build_run_folder(run_dir, new_record, job.write, run, job.log_name, stage=stage)
