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

import contextlib
import json
import shutil
import signal
import socket
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from wrapper.analysis.energy import budget_keys
from wrapper.campaign.store import STUDY_JSON, RESULT_JSON, item_lock, read_result, remove_leftovers, result_stamp
from wrapper.errors import Interrupted, RunTimeout
from wrapper.fileio import json_text, write_text_atomic
from wrapper.identity import code_identity
from wrapper.signals import raise_on_stop_signals

__all__ = ["RESULT_JSON", "execute", "main", "run_agglomerate", "run_compression"]


def run_agglomerate(job: dict[str, Any]) -> dict[str, Any]:
    from wrapper.microstructure import AgglomerateParameters, NetworkSettings, PackingSettings, generate_agglomerate
    from wrapper.microstructure.models import model_from_mapping
    from wrapper.microstructure.io import write_agglomerate

    folder = Path(job["folder"])
    with item_lock(folder):
        if job.get("regenerate") and read_generator_identity(folder) != code_identity()["generator"]:
            # Made by another generator (study run --rerun-stale): built again by this one.
            # (Checked under the lock: a second coordinator may have rebuilt it meanwhile.)
            shutil.rmtree(folder, ignore_errors=True)
        if (folder / "summary.json").exists():
            return {"status": "ok", "skipped": True}
        remove_leftovers(folder)
        params = (model_from_mapping(job["model"]) if "model" in job
                  else AgglomerateParameters.from_mapping(job["parameters"]))
        packing = PackingSettings.from_mapping(job["packing"])
        network = NetworkSettings.from_mapping(job.get("network", {}))
        agg = generate_agglomerate(params, job["seed"], packing=packing, network=network)
        write_agglomerate(agg, folder)
        identity = code_identity()
        write_text_atomic(folder / GENERATOR_JSON, json_text({"version": identity["version"],
                                                              "generator": identity["generator"]}))
    return {"status": "ok", "n_particles": agg.n_particles, "n_bonds": len(agg.bonds)}


#: Which generator made a study's agglomerate (``wrapper.identity``), in its folder.
GENERATOR_JSON = "generator.json"


def read_generator_identity(folder: Path) -> str | None:
    """The generator identity recorded in an agglomerate folder (None: none recorded)."""
    try:
        value = json.loads((Path(folder) / GENERATOR_JSON).read_text(encoding="utf-8")).get("generator")
    except (OSError, ValueError, AttributeError):
        return None
    return value if isinstance(value, str) else None


def run_identity(agglomerate_folder: Path) -> dict[str, Any]:
    """The model identity of a run made now on the agglomerate of ``agglomerate_folder``:
    this code's simulation and analysis, the generator that made the agglomerate."""
    identity = dict(code_identity())
    if (Path(agglomerate_folder) / "summary.json").is_file():  # (else: none made yet, e.g. it failed)
        identity["generator"] = read_generator_identity(agglomerate_folder) or "unrecorded"
    return identity


def stop_on_sigterm() -> None:
    """In a task's process: SIGTERM and SIGHUP raise Interrupted (a clean stop); SIGINT is
    the coordinator's to handle (a terminal's Ctrl-C reaches every process of the group)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise_on_stop_signals((signal.SIGTERM, signal.SIGHUP))


@contextlib.contextmanager
def time_limit(seconds: float | None) -> Any:
    """Raise RunTimeout in the body once ``seconds`` of wall time have passed (SIGALRM; the
    LAMMPS driver returns to Python between chunks, where it arrives). None: no limit."""
    if not seconds:
        yield
        return

    def expired(signum: int, frame: Any) -> None:  # noqa: ARG001
        raise RunTimeout(f"the run exceeded its time limit of {seconds:g} s (--run-timeout) and was stopped")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, float(seconds))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def run_compression(job: dict[str, Any], timeout: float | None = None) -> dict[str, Any]:
    run_dir = Path(job["folder"])
    # A killed coordinator may leave an orphaned task on the same run, and another
    # coordinator on the same folder runs the same tasks: the lock makes the second one
    # wait and then find the finished result.
    with item_lock(run_dir):
        old = read_result(run_dir)
        # A finished result is kept, unless the coordinator asked for this very one to be
        # replaced (``rerun``: made by other code, study run --rerun-stale).
        if old is not None and ((old.get("status") == "ok" and not job.get("rerun"))
                                or result_stamp(run_dir) != job.get("seen")):
            return {**old, "found": True}
        remove_leftovers(run_dir)
        return _compress_and_analyze(job, run_dir, timeout)


#: What an impact run's result keeps of its fragments.json (the study table's impact
#: columns, ``wrapper.campaign.table.IMPACT_COLUMNS``): these keys, and those of its end.
IMPACT_KEYS = ("velocity", "angle", "mass", "mass_specific_energy", "impact_energy", "peak_force",
               "contact_duration", "rebound_ratio", "rebound_speed_ratio")
IMPACT_END_KEYS = ("broken", "n_fragments", "largest_share", "debris_share", "damage_ratio", "n_broken_bonds",
                   "n_bonds")


#: ... and of its energy budget at the end (``wrapper.analysis.energy``), where it has one.
IMPACT_BUDGET_KEYS = budget_keys("end")


def impact_summary(fragments: dict[str, Any]) -> dict[str, Any]:
    """An impact run's characteristics for the study table (SI units), with its fragments'
    size distribution (diameters [m] and Q3) and its energy budget at the end (None where
    the run folder records none)."""
    end = fragments["end"]
    return {**{k: fragments[k] for k in IMPACT_KEYS}, **{k: end[k] for k in IMPACT_END_KEYS},
            **{k: fragments.get(k) for k in IMPACT_BUDGET_KEYS}, "size_distribution": end["size_distribution"]}


def _compress_and_analyze(job: dict[str, Any], run_dir: Path, timeout: float | None = None) -> dict[str, Any]:
    from wrapper.analysis.run_analysis import analyze_run
    from wrapper.deck.records import settings_from_record
    from wrapper.run.compress import compress
    from wrapper.run.folder import EngineError, log_tail
    from wrapper.run.lammps.driver import LOG_NAME

    settings = settings_from_record(job["simulation"])
    t0 = time.time()
    result: dict[str, Any] = {"run_id": job["run_id"], "direction": job["direction"],
                              "model": run_identity(Path(job["agglomerate_folder"]))}
    try:
        if job.get("test", "compression") == "impact":
            from wrapper.analysis.fragment_analysis import analyze_fragments
            from wrapper.run.impact import impact

            with time_limit(timeout):
                record = impact(job["agglomerate_folder"], run_dir, settings, job["direction"], progress=False)
            fragments = analyze_fragments(run_dir, plot=job.get("plot", False))
            result.update(status="ok", impact=impact_summary(fragments), steps=record["steps_done"],
                          stop_reason=record["stop_reason"], timestep=record["deck"]["timestep"],
                          run_wall_time=record["wall_time"])
        else:
            with time_limit(timeout):
                record = compress(job["agglomerate_folder"], run_dir, settings, job["direction"], progress=False)
            breakage = analyze_run(run_dir, plot=job.get("plot", False))
            result.update(status="ok", breakage=breakage.to_dict(), steps=record["steps_done"],
                          stopped_early=record["stopped_early"], timestep=record["deck"]["timestep"],
                          run_wall_time=record["wall_time"])
    except EngineError as exc:
        result.update(status="failed", error=str(exc), log_tail=exc.log_tail)
    except RunTimeout as exc:  # the run folder is kept (published as failed) with its log
        result.update(status="failed", error=str(exc), log_tail=log_tail(run_dir / LOG_NAME))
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


def execute(job: dict[str, Any], timeout: float | None = None) -> dict[str, Any]:
    """Run one job (``kind`` agglomerate or run); a run stops after ``timeout`` seconds."""
    problem = unseen_study_folder(job)
    if problem is not None:
        return {"status": "failed", "error": problem, "unrecorded": True}
    if job["kind"] == "agglomerate":
        try:
            return run_agglomerate(job)
        except Exception as exc:
            return {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
    return run_compression(job, timeout)


def main(argv: list[str]) -> int:
    """``python -m wrapper.campaign.task JOB.json RESULT.json [TIMEOUT]``; exits 0 when it
    wrote its result, 128 + N when signal N stopped it."""
    stop_on_sigterm()
    job = json.loads(Path(argv[0]).read_text())
    timeout = float(argv[2]) if len(argv) > 2 else None
    try:
        result = execute(job, timeout)
    except Interrupted as exc:
        return exc.exit_code
    write_text_atomic(Path(argv[1]), json.dumps(result, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
