"""Whether a run folder holds a finished run, and its ``run.json`` read defensively.

A run is built in a stage folder ``.NAME.xxxxxxxx.tmp`` beside its run folder and renamed
into place when it ends (``wrapper.run.folder``); ``run.json`` says how it ended
(``status``: ``ok``, or ``running``, ``failed``, ``interrupted``). The analyses refuse a
stage folder and a run whose status is not ``ok`` unless asked for a partial analysis
(``partial=True``, ``coreshell analyze --partial``): their outputs then say
``"partial": true``. A folder without ``run.json`` (a kept deck run by plain ``lmp``) is
analysed as it stands.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from wrapper.errors import DataError, ParameterError
from wrapper.run.folder import RUN_JSON, read_run_json  # noqa: F401 (read_run_json: re-exported)

#: The name of a stage folder (``wrapper.fileio.new_stage``): ``.NAME.xxxxxxxx.tmp``.
STAGE_NAME = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp$")
PARTIAL_HINT = "--partial (partial=True) analyses it as far as it got"


def unfinished_reason(run_dir: str | Path, record: dict[str, Any] | None) -> str | None:
    """Why ``run_dir`` holds no finished run (a stage folder, or a status other than
    ``ok``), or None."""
    run_dir = Path(run_dir)
    if STAGE_NAME.match(run_dir.resolve().name if run_dir.name in ("", ".", "..") else run_dir.name):
        return (f"{run_dir} is the stage folder of a run that is still being built or was killed "
                f"(.NAME.xxxxxxxx.tmp), not a finished run")
    if record is not None and record.get("status") != "ok":
        status = record.get("status")
        said = f"says status {status!r}" if status is not None else "has no status"
        return f"{run_dir / RUN_JSON} {said}: the run did not finish"
    return None


def check_finished(run_dir: str | Path, record: dict[str, Any] | None, partial: bool) -> bool:
    """Refuse an unfinished run (:func:`unfinished_reason`) unless ``partial``; return
    whether the analysis is a partial one (an unfinished run analysed as far as it got)."""
    if not isinstance(partial, bool):
        raise ParameterError(f"partial must be true or false, got {partial!r}")
    reason = unfinished_reason(run_dir, record)
    if reason is not None and not partial:
        raise DataError(f"{reason}; {PARTIAL_HINT}")
    return reason is not None
