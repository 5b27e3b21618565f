"""The study folder on disk: per-item results, per-item locks, leftovers of killed tasks.

Shared by the coordinator (``runner``), the tasks (``task``) and the study table
(``table``), so that none of them imports another for it.

Every item (an agglomerate folder, a run folder, the study table) has a lock file beside
it, ``.NAME.lock`` (``flock``; it works across the nodes of a cluster on NFS v4 and most
shared file systems). Whoever builds an item holds its lock: a task while it generates an
agglomerate or compresses a run (its stage folders ``.NAME.xxxx.tmp`` live only while the
lock is held), a coordinator while it rewrites the study table. That is what makes
several coordinators on one study folder safe: a run is built once, a stage folder in use
is never cleaned away, the table files are never written by two processes at once.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import shutil
from pathlib import Path
from typing import Any, Iterator

from wrapper.fileio import json_text, write_text_atomic

RESULT_JSON = "result.json"
#: The resolved study a study folder was run with (written by the coordinator first).
STUDY_JSON = "study.json"


def lock_path(item: Path) -> Path:
    item = Path(item)
    return item.parent / f".{item.name}.lock"


@contextlib.contextmanager
def item_lock(item: Path, *, blocking: bool = True) -> Iterator[bool]:
    """Hold the lock of ``item`` (a path in the study folder) for the body.

    Blocking: waits for the holder and yields True. Non-blocking: yields False at once
    (holding nothing) when another process holds it.
    """
    path = lock_path(item)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        yield True  # closing the file releases the lock


def result_stamp(folder: Path) -> str | None:
    """An identity of the result file of ``folder`` as it is now (None: there is none).

    A coordinator records the stamp it saw when it planned a task; a task or coordinator
    that finds another stamp under the lock knows that someone else has dealt with the run
    meanwhile.
    """
    try:
        data = (Path(folder) / RESULT_JSON).read_bytes()
    except (FileNotFoundError, NotADirectoryError):
        return None
    return hashlib.sha256(data).hexdigest()


def read_result(folder: Path) -> dict[str, Any] | None:
    """The result of a run folder, or None if it has none (or an unreadable one)."""
    path = Path(folder) / RESULT_JSON
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None  # an unreadable result counts as missing and is run again


def record_result(folder: Path, result: dict[str, Any], seen: str | None) -> bool:
    """Write ``result`` as the result of ``folder`` unless someone else got there first.

    Written only if the run's lock is free (no task works on it) and its result is still
    the one stamped ``seen``. Returns whether it was written.
    """
    folder = Path(folder)
    with item_lock(folder, blocking=False) as got:
        if not got or result_stamp(folder) != seen:
            return False
        folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(folder / RESULT_JSON, json_text(result))
        return True


def remove_leftovers(item: Path) -> None:
    """Remove the temporary folders beside ``item`` (``.NAME.xxxx.tmp`` / ``.old``).

    Call it while holding the item's lock: whoever made them held the lock too, so they
    are the leftovers of a task that was killed.
    """
    item = Path(item)
    for p in item.parent.glob(f".{item.name}.*"):
        if p.name.endswith((".tmp", ".old")) and p.is_dir():
            shutil.rmtree(p, ignore_errors=True)


def clean_stale(out: Path) -> None:
    """Remove temporary folders of tasks that were killed (``.NAME.xxxx.tmp`` / ``.old``).

    Only those whose item's lock is free: a folder whose lock is held belongs to a task at
    work (of this coordinator's previous life, or of another coordinator on the folder),
    or to a killed task whose process has not quite gone yet; the next task on that item
    removes them once it holds the lock (``remove_leftovers``).
    """
    for sub in ("agglomerates", "runs"):
        folder = Path(out) / sub
        if not folder.is_dir():
            continue
        # Run ids and agglomerate keys hold no dot: ``.NAME.xxxx.tmp`` belongs to NAME.
        names = {p.name[1:].split(".")[0] for p in folder.iterdir()
                 if p.name.startswith(".") and p.name.endswith((".tmp", ".old"))}
        for name in sorted(names):
            with item_lock(folder / name, blocking=False) as got:
                if got:
                    remove_leftovers(folder / name)
