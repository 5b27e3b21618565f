"""Re-analyse the finished runs of a study folder after the analysis changed.

``reanalyze_study(DIR)`` recomputes the breakage of every finished run of a study folder
from its raw files (``force.csv``, ``broken_bonds.csv``, the data file), without running
anything again, and where the result differs from the recorded one rewrites the run's
``breakage.json`` and ``result.json`` (each atomically: a temporary file, then a rename),
then rebuilds ``results.csv`` and ``results.parquet`` under the table's lock.

Safe beside a running coordinator and resumable, like ``study run``: a run whose lock is
held (a task works on it) is left alone and counted as busy; failed and missing runs are
not touched; a re-analysed result's model identity (``wrapper.identity``) gets this code's
analysis part, so a study resumed after an analysis change counts it current; a killed
re-analysis leaves every run either as it was or re-analysed, and
run again it rewrites only what still differs. The report says how many results changed
and by how much, per characteristic (SI units as in the table).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from wrapper.campaign.runner import load_study
from wrapper.campaign.store import RESULT_JSON, item_lock, read_result
from wrapper.campaign.table import write_table
from wrapper.errors import CoreShellError, DataError
from wrapper.fileio import json_text, write_text_atomic
from wrapper.identity import code_identity
from wrapper.progress import LineProgress, progress_mode

#: Numeric characteristics whose change the report gives (keys of Breakage.to_dict()).
COMPARED = ("breakage_energy", "breakage_force", "deformation_at_breakage", "peak_force", "energy_at_peak",
            "deformation_at_peak", "largest_fragment_fraction", "n_broken_bonds", "n_fragments")
#: Those of an impact study (keys of its results' "impact", ``task.impact_summary``).
IMPACT_COMPARED = ("peak_force", "contact_duration", "rebound_ratio", "rebound_speed_ratio", "n_fragments",
                   "largest_share", "debris_share", "damage_ratio", "n_broken_bonds")


def _relative_change(old: Any, new: Any) -> float | None:
    if not isinstance(old, (int, float)) or not isinstance(new, (int, float)):
        return None if old == new else math.inf
    if old == new:
        return 0.0
    return abs(new - old) / abs(old) if old != 0 else math.inf


def _reanalyze_run(folder: Path, run_id: str, result: dict[str, Any], impact: bool, analysis: str, version: str,
                   counts: dict[str, int], changes: dict[str, list[float]], flipped: list[str]) -> None:
    """Re-analyse one finished run (its lock held) and rewrite what differs."""
    from wrapper.analysis.fragment_analysis import FRAGMENTS_JSON, read_impact_fragments
    from wrapper.analysis.run_analysis import BREAKAGE_JSON, read_breakage
    from wrapper.campaign.task import impact_summary

    if impact:  # an impact run: its fragments (fragments.json, the result's "impact")
        fragments = read_impact_fragments(folder)
        key, new, files = "impact", impact_summary(fragments), {FRAGMENTS_JSON: fragments}
    else:
        new = read_breakage(folder).result.to_dict()
        key, files = "breakage", {BREAKAGE_JSON: new}
    old = result.get(key, {})
    # The result is now this code's analysis (wrapper.identity): its model says so,
    # so that a study resumed after an analysis change does not count it stale.
    model = result.get("model")
    restamped = isinstance(model, dict) and model.get("analysis") != analysis
    if isinstance(model, dict):
        result = {**result, "model": {**model, "analysis": analysis}}
    if new == old:
        counts["unchanged"] += 1
        if restamped:
            write_text_atomic(folder / RESULT_JSON, json_text(result))
        return
    counts["changed"] += 1
    for name in changes:
        change = _relative_change(old.get(name), new.get(name))
        if change:
            changes[name].append(change)
    if old.get("broken") != new.get("broken"):
        flipped.append(run_id)
    for name, content in files.items():
        write_text_atomic(folder / name, json_text(content))
    record = {**result, key: new,
              "reanalyzed": {"coreshell_version": version, "time": time.time(), f"previous_{key}": old}}
    write_text_atomic(folder / RESULT_JSON, json_text(record))


def reanalyze_study(out: str | Path, *, progress: bool | str | None = None) -> dict[str, Any]:
    """Re-analyse the finished runs of the study folder ``out`` (see the module docstring).

    Returns counts (``finished``, ``changed``, ``unchanged``, ``busy``, ``failed``,
    ``missing``), the runs whose breakage decision flipped, and per characteristic the
    number of runs it changed in and the largest and mean relative change among them.
    """
    from wrapper import __version__ as version

    out = Path(out).resolve()
    study = load_study(out)
    analysis = code_identity()["analysis"]
    plan = study.run_plan()
    counts = {"planned": len(plan), "finished": 0, "changed": 0, "unchanged": 0, "busy": 0, "failed": 0,
              "missing": 0}
    impact = study.test == "impact"
    changes: dict[str, list[float]] = {key: [] for key in (IMPACT_COMPARED if impact else COMPARED)}
    flipped: list[str] = []
    unreadable: list[str] = []
    mode = progress_mode(progress)
    bar = lines = None
    if mode == "bar":
        from tqdm import tqdm

        bar = tqdm(total=len(plan), unit="run", desc="reanalyze")
    elif mode == "lines":
        lines = LineProgress("reanalyze", len(plan), "runs", number="{:d}", interval=10.0)
    for k, run in enumerate(plan, 1):
        folder = out / run.folder
        with item_lock(folder, blocking=False) as free:
            result = read_result(folder) if free else None
            if not free:
                counts["busy"] += 1
            elif result is None:
                counts["missing"] += 1
            elif result.get("status") != "ok":
                counts["failed"] += 1
            else:
                counts["finished"] += 1
                try:
                    _reanalyze_run(folder, run.run_id, result, impact, analysis, version, counts, changes,
                                   flipped)
                except CoreShellError as exc:  # e.g. a file missing: left as it was, named below
                    unreadable.append(f"{run.run_id}: {exc}")
        if bar is not None:
            bar.update(1)
        elif lines is not None:
            lines.update(k, f"{counts['changed']} changed")
    if bar is not None:
        bar.close()
    write_table(study, out)
    if unreadable:
        # The others are re-analysed and the table rebuilt; these stay as they were.
        raise DataError(f"{len(unreadable)} of {counts['finished']} finished runs could not be re-analysed "
                        f"and were left as they were (the others were re-analysed, the table rebuilt): "
                        + "; ".join(unreadable))
    summary = {key: {"runs": len(v), "max_relative_change": max(v), "mean_relative_change": sum(v) / len(v)}
               for key, v in changes.items() if v}
    return {"folder": str(out), **counts, "broken_flipped": flipped, "changes": summary}
