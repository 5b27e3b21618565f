"""One task of a study, run in a fresh process: ``python -m wrapper.campaign.task JOB RESULT``,
or a child forked by ``wrapper.campaign.launcher``.

LAMMPS keeps process-wide state (MPI), so every compression gets its own interpreter. A
task is either ``agglomerate`` (generate and write an agglomerate folder) or ``run``
(compress one agglomerate along one direction, analyse it, write ``result.json``). The
task records failures itself (status ``failed``, the error and the log's last lines);
it exits 0 whenever it managed to write its result.

Each task holds its item's lock (``wrapper.campaign.store``) while it works: a second task
on the same agglomerate or run (an orphan of a killed coordinator, or a task of another
coordinator on the same study folder) waits for it and then finds its result. A run task
compresses only if the run's result is still the one its coordinator saw when it planned
the task (``job["seen"]``, the result's stamp; absent: none); otherwise it returns the
result it finds, marked ``"found": True``.
"""

from __future__ import annotations

import json
import socket
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from wrapper.campaign.store import STUDY_JSON, RESULT_JSON, item_lock, read_result, remove_leftovers, result_stamp
from wrapper.fileio import json_text, write_text_atomic

__all__ = ["RESULT_JSON", "execute", "main", "run_agglomerate", "run_compression"]


def run_agglomerate(job: dict[str, Any]) -> dict[str, Any]:
    from wrapper.microstructure import AgglomerateParameters, NetworkSettings, PackingSettings, generate_agglomerate
    from wrapper.microstructure.models import model_from_mapping
    from wrapper.microstructure.io import write_agglomerate

    folder = Path(job["folder"])
    with item_lock(folder):
        if (folder / "summary.json").exists():
            return {"status": "ok", "skipped": True}
        remove_leftovers(folder)
        params = (model_from_mapping(job["model"]) if "model" in job
                  else AgglomerateParameters.from_mapping(job["parameters"]))
        packing = PackingSettings.from_mapping(job["packing"])
        network = NetworkSettings.from_mapping(job.get("network", {}))
        agg = generate_agglomerate(params, job["seed"], packing=packing, network=network)
        write_agglomerate(agg, folder)
    return {"status": "ok", "n_particles": agg.n_particles, "n_bonds": len(agg.bonds)}


def run_compression(job: dict[str, Any]) -> dict[str, Any]:
    run_dir = Path(job["folder"])
    # A killed coordinator may leave an orphaned task on the same run, and another
    # coordinator on the same folder runs the same tasks: the lock makes the second one
    # wait and then find the finished result.
    with item_lock(run_dir):
        old = read_result(run_dir)
        if old is not None and (old.get("status") == "ok" or result_stamp(run_dir) != job.get("seen")):
            return {**old, "found": True}
        remove_leftovers(run_dir)
        return _compress_and_analyze(job, run_dir)


#: What an impact run's result keeps of its fragments.json (the study table's impact
#: columns, ``wrapper.campaign.table.IMPACT_COLUMNS``): these keys, and those of its end.
IMPACT_KEYS = ("velocity", "angle", "mass", "mass_specific_energy", "impact_energy", "peak_force",
               "contact_duration", "rebound_ratio", "rebound_speed_ratio")
IMPACT_END_KEYS = ("broken", "n_fragments", "largest_share", "debris_share", "damage_ratio", "n_broken_bonds",
                   "n_bonds")


def impact_summary(fragments: dict[str, Any]) -> dict[str, Any]:
    """An impact run's characteristics for the study table (SI units), with its fragments'
    size distribution (diameters [m] and Q3)."""
    end = fragments["end"]
    return {**{k: fragments[k] for k in IMPACT_KEYS}, **{k: end[k] for k in IMPACT_END_KEYS},
            "size_distribution": end["size_distribution"]}


def _compress_and_analyze(job: dict[str, Any], run_dir: Path) -> dict[str, Any]:
    from wrapper.analysis.run_analysis import analyze_run
    from wrapper.deck.settings import SimulationSettings
    from wrapper.run.compress import compress
    from wrapper.run.lammps.driver import LammpsError
    from wrapper.run.musen.cmusen import MusenError

    settings = SimulationSettings.from_record(job["simulation"])
    t0 = time.time()
    result: dict[str, Any] = {"run_id": job["run_id"], "direction": job["direction"]}
    try:
        if job.get("test", "compression") == "impact":
            from wrapper.analysis.fragment_analysis import analyze_fragments
            from wrapper.run.impact import impact

            record = impact(job["agglomerate_folder"], run_dir, settings, job["direction"], progress=False)
            fragments = analyze_fragments(run_dir, plot=job.get("plot", False))
            result.update(status="ok", impact=impact_summary(fragments), steps=record["steps_done"],
                          stop_reason=record["stop_reason"], timestep=record["deck"]["timestep"],
                          run_wall_time=record["wall_time"])
        else:
            record = compress(job["agglomerate_folder"], run_dir, settings, job["direction"], progress=False)
            breakage = analyze_run(run_dir, plot=job.get("plot", False))
            result.update(status="ok", breakage=breakage.to_dict(), steps=record["steps_done"],
                          stopped_early=record["stopped_early"], timestep=record["deck"]["timestep"],
                          run_wall_time=record["wall_time"])
    except (LammpsError, MusenError) as exc:
        result.update(status="failed", error=str(exc), log_tail=exc.log_tail)
    except Exception as exc:  # any other failure is recorded too, and the study goes on
        result.update(status="failed", error=f"{type(exc).__name__}: {exc}",
                      log_tail="".join(traceback.format_exc().splitlines(keepends=True)[-15:]))
    result["wall_time"] = time.time() - t0
    run_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(run_dir / RESULT_JSON, json_text(result))
    return result


def unseen_study_folder(job: dict[str, Any]) -> str | None:
    """Why this process cannot work on the job's study folder, or None.

    A job's folder is ``STUDY/agglomerates/KEY`` or ``STUDY/runs/ID``; the coordinator
    writes ``STUDY/study.json`` before any job. A worker that does not see it (the study
    folder is not on a file system this machine shares) must not create a folder of that
    name here: the run would land on the wrong machine."""
    study = Path(job["folder"]).parents[1]
    if not study.is_absolute():
        return f"the study folder {study} is not an absolute path (jobs of older coordinators); start the study again"
    if not (study / STUDY_JSON).is_file():
        return (f"the study folder {study} is not visible on this worker (host {socket.gethostname()}): "
                "a study's folder must be on a file system that the coordinator and every worker share")
    return None


def execute(job: dict[str, Any]) -> dict[str, Any]:
    problem = unseen_study_folder(job)
    if problem is not None:
        return {"status": "failed", "error": problem, "unrecorded": True}
    if job["kind"] == "agglomerate":
        try:
            return run_agglomerate(job)
        except Exception as exc:
            return {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
    return run_compression(job)


def main(argv: list[str]) -> int:
    """``python -m wrapper.campaign.task JOB.json RESULT.json``"""
    job = json.loads(Path(argv[0]).read_text())
    result = execute(job)
    write_text_atomic(Path(argv[1]), json.dumps(result, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
