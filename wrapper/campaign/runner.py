"""Run a study: a local process pool by default, a Dask distributed cluster on request.

Layout of a study folder::

    DIR/study.json                     the resolved study (what is planned)
    DIR/agglomerates/<key>/            one folder per agglomerate (coreshell generate)
    DIR/runs/<run_id>/                 one folder per compression (deck, curves, breakage,
                                       result.json)
    DIR/results.csv, results.parquet   the study table, rebuilt from the results by the
                                       coordinator (under its lock: one writer at a time)

Every task runs in a fresh process: LAMMPS holds process-wide state, and a crash of one
run cannot take the others down. Locally a pool of N threads runs them, each thread
forking them from its warm launcher (``wrapper.campaign.launcher``: the package already
imported, no start-up cost per run); with ``scheduler`` each task is submitted to a Dask
cluster, whose worker starts a new interpreter (``python -m wrapper.campaign.task``) for
it. The study folder must be on a file system the workers share.

Resuming: a run whose ``result.json`` exists is not run again (``retry_failed`` reruns the
failed ones); its identity is the hash of everything that determines it. A study killed at
any moment and started again ends with every run present exactly once: results are written
atomically, run folders are published by rename, and a run being worked on is locked.

Several coordinators on one study folder (a study restarted while it still runs, or one
coordinator per node of a cluster) cooperate: each plans the runs missing when it starts,
a task waits for the lock of a run another coordinator's task is working on and then
returns that result instead of running it again (counted as ``done_elsewhere``), every
file is written through a temporary file of its own, and the study table is rebuilt from
the results on disk under the table's lock (``wrapper.campaign.store``).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator

from wrapper.campaign.study import PlannedAgglomerate, PlannedRun, Study
from wrapper.campaign.store import STUDY_JSON, clean_stale, read_result, record_result, result_stamp
from wrapper.campaign.table import write_table
from wrapper.errors import ParameterError
from wrapper.fileio import json_text, write_text_atomic
from wrapper.progress import LineProgress, progress_mode

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["execute_in_subprocess", "load_study", "read_result", "run_study", "study_counts", "study_results"]

TABLE_INTERVAL = 5.0  # s between rewrites of the study table while running


class _Launcher:
    """One warm launcher process (``wrapper.campaign.launcher``) per worker thread."""

    def __init__(self) -> None:
        env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
        self.proc = subprocess.Popen([sys.executable, "-m", "wrapper.campaign.launcher"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env)
        if self.proc.stdout.readline().strip() != "ready":
            raise RuntimeError("the task launcher did not start")

    def run(self, job_path: str, result_path: str) -> int:
        self.proc.stdin.write(f"{job_path} {result_path}\n")
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline()
        if not answer:
            raise RuntimeError("the task launcher died")
        return int(answer)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.proc.stdin.close()
            self.proc.wait(timeout=10)


_local = threading.local()
_launchers: list[_Launcher] = []
_launchers_lock = threading.Lock()


def _run_fresh(job_path: str, result_path: str, warm: bool) -> tuple[int, str]:
    """Run the task in a fresh process: forked by this thread's launcher if ``warm``."""
    if warm:
        for _ in range(2):  # a dead launcher is replaced once
            launcher = getattr(_local, "launcher", None)
            try:
                if launcher is None:
                    launcher = _local.launcher = _Launcher()
                    with _launchers_lock:
                        _launchers.append(launcher)
                return launcher.run(job_path, result_path), ""
            except (RuntimeError, OSError, ValueError):
                _local.launcher = None
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-m", "wrapper.campaign.task", job_path, result_path],
                          capture_output=True, text=True, env=env)
    return done.returncode, done.stderr


def close_launchers() -> None:
    with _launchers_lock:
        while _launchers:
            _launchers.pop().close()


def execute_in_subprocess(job: dict[str, Any], warm: bool = False) -> dict[str, Any]:
    """Run one task in a fresh process and return its result (locally or on a worker).

    ``warm``: fork it from this thread's launcher (the local pool); otherwise start a new
    interpreter (Dask workers).
    """
    fd, job_path = tempfile.mkstemp(suffix=".json", prefix="coreshell-job-")
    with os.fdopen(fd, "w") as fh:
        json.dump(job, fh)
    result_path = job_path[:-5] + ".result.json"
    started = time.perf_counter()
    try:
        code, stderr = _run_fresh(job_path, result_path, warm)
        elapsed = time.perf_counter() - started
        if code == 0 and os.path.exists(result_path):
            result = json.loads(Path(result_path).read_text())
            result["process_time"] = elapsed  # the task's fresh process, start to end [s]
            return result
    finally:
        for path in (job_path, result_path):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
    result = {"status": "failed", "error": f"task process exited with code {code}",
              "log_tail": (stderr or "")[-3000:]}
    if job["kind"] == "run":
        # The process died before it could record itself (e.g. a crash inside LAMMPS);
        # recorded unless another process works on the run or has recorded it meanwhile.
        record_result(Path(job["folder"]), {**result, "run_id": job["run_id"], "direction": job["direction"]},
                      job.get("seen"))
    return result


def _agglomerate_job(out: Path, agg: PlannedAgglomerate, study: Study) -> dict[str, Any]:
    kind = "model" if study.model is not None else "parameters"
    return {"kind": "agglomerate", "folder": str(out / agg.folder), kind: agg.parameters.to_dict(),
            "packing": study.packing.to_dict(), "network": study.network.to_dict(), "seed": agg.seed}


def _run_job(out: Path, run: PlannedRun, study: Study, seen: str | None) -> dict[str, Any]:
    simulation = run.simulation if run.simulation is not None else study.simulation
    return {"kind": "run", "run_id": run.run_id, "folder": str(out / run.folder),
            "agglomerate_folder": str(out / run.agglomerate.folder), "test": study.test,
            "simulation": simulation.to_dict(), "direction": list(run.direction), "seen": seen}


@contextlib.contextmanager
def _executor(workers: int, scheduler: Any) -> Iterator[tuple[Callable, Callable]]:
    """(submit(job) -> future, as_completed(futures)) for the local pool or a Dask cluster."""
    if scheduler is None:
        try:
            with cf.ThreadPoolExecutor(max_workers=workers) as pool:
                yield (lambda job: pool.submit(execute_in_subprocess, job, True)), cf.as_completed
        finally:
            close_launchers()
        return
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover - distributed is a dependency
        raise ParameterError("--scheduler needs the 'distributed' package") from None
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        yield (lambda job: client.submit(execute_in_subprocess, job, pure=False)), as_completed
    finally:
        if client is not scheduler:
            client.close()


class _StudyProgress:
    """Runs done of a study: a tqdm bar, a line per finished run, or nothing."""

    def __init__(self, total: int, progress: bool | str | None) -> None:
        self.mode = progress_mode(progress)
        self.total = total
        self.bar = self.lines = None
        if total == 0 or self.mode == "off":
            return
        if self.mode == "bar":
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="run", desc="study")
        else:
            self.lines = LineProgress("study", total, "runs", number="{:d}")

    def agglomerate(self, done: int, total: int) -> None:
        if self.lines is not None:
            sys.stderr.write(f"study: {done}/{total} agglomerates generated\n")
            sys.stderr.flush()

    def run(self, done: dict[str, int], elsewhere: int) -> None:
        finished = done["finished"] + done["failed"] + elsewhere
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(finished=done["finished"], failed=done["failed"],
                                 remaining=self.total - finished)
        elif self.lines is not None:
            extra = f"{done['failed']} failed" + (f", {elsewhere} by another process" if elsewhere else "")
            self.lines.update(finished, extra)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def study_counts(study: Study, out: Path) -> dict[str, Any]:
    """Finished (ok), failed and missing runs of a study folder."""
    counts = {"planned": 0, "finished": 0, "failed": 0, "missing": 0, "failed_runs": []}
    for run in study.run_plan():
        counts["planned"] += 1
        result = read_result(out / run.folder)
        if result is None:
            counts["missing"] += 1
        elif result.get("status") == "ok":
            counts["finished"] += 1
        else:
            counts["failed"] += 1
            counts["failed_runs"].append((run.run_id, str(result.get("error", "")).splitlines()[0:1]))
    return counts


def load_study(out: str | Path) -> Study:
    """The study a study folder was run with (its ``study.json``)."""
    path = Path(out) / STUDY_JSON
    if not path.is_file():
        raise ParameterError(f"{path} is missing: not a study folder")
    return Study.from_dict(json.loads(path.read_text(encoding="utf-8")))


def study_results(out: str | Path) -> "pd.DataFrame":
    """The table of a study folder, rebuilt from the results on disk: one row per
    finished or failed run (``status`` ok or failed; missing runs have none), the columns of ``results.csv`` (SI units:
    ``breakage_energy`` [J], ``breakage_force`` [N], deformations as fractions of the
    agglomerate's height). Read-only: safe while the study runs."""
    from wrapper.campaign.table import study_table

    return study_table(load_study(out), Path(out))


def run_study(
    study: Study,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool | str | None = None,
    retry_failed: bool = False,
) -> dict[str, Any]:
    """Run every missing task of ``study`` into ``out_dir``; return the final counts.

    ``workers``: processes of the local pool (default: the CPU count). ``scheduler``: the
    address of a Dask scheduler (``tcp://host:8786``) or a ``distributed.Client``.
    ``progress``: a bar on a terminal, a line per finished run without one (the default,
    ``None``), or nothing (``False``); see :mod:`wrapper.progress`.
    """
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise ParameterError("workers must be >= 1")
    # Absolute: every path in a job means the same on every worker, wherever it started.
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    (out / "agglomerates").mkdir(exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    write_text_atomic(out / STUDY_JSON, json_text(study.to_dict()))
    clean_stale(out)

    runs = study.run_plan()
    todo = []
    seen: dict[str, str | None] = {}  # run id -> stamp of its result when planned
    for run in runs:
        stamp = result_stamp(out / run.folder)
        result = None if stamp is None else read_result(out / run.folder)
        if result is None or (retry_failed and result.get("status") != "ok"):
            todo.append(run)
            seen[run.run_id] = stamp
    needed = {run.agglomerate.key: run.agglomerate for run in todo}
    agg_todo = [a for a in needed.values() if not (out / a.folder / "summary.json").exists()]

    done = {"finished": 0, "failed": 0}
    elsewhere = 0  # runs of ``todo`` that another process did meanwhile
    process_time = 0.0
    shown = _StudyProgress(len(todo), progress)
    last_table = time.monotonic()
    with _executor(workers, scheduler) as (submit, as_completed):
        failed_aggs: dict[str, str] = {}
        futures = {submit(_agglomerate_job(out, a, study)): a for a in agg_todo}
        for k, fut in enumerate(as_completed(list(futures)), 1):
            result = fut.result()
            if result.get("status") != "ok":
                failed_aggs[futures[fut].key] = result.get("error", "agglomerate generation failed")
            shown.agglomerate(k, len(futures))
        run_futures = {}
        for run in todo:
            if run.agglomerate.key in failed_aggs:
                result = {"status": "failed", "run_id": run.run_id, "direction": list(run.direction),
                          "error": f"agglomerate not generated: {failed_aggs[run.agglomerate.key]}"}
                if record_result(out / run.folder, result, seen[run.run_id]):
                    done["failed"] += 1
                else:
                    elsewhere += 1
                shown.run(done, elsewhere)
                continue
            run_futures[submit(_run_job(out, run, study, seen[run.run_id]))] = run
        for fut in as_completed(list(run_futures)):
            result = fut.result()
            if result.pop("unrecorded", False):
                # The worker could not write it (it does not see the study folder): the
                # coordinator records the failure, so the table shows it and
                # --retry-failed runs it again.
                run = run_futures[fut]
                record_result(out / run.folder, {**result, "run_id": run.run_id, "direction": list(run.direction)},
                              seen[run.run_id])
            if result.get("found"):
                elsewhere += 1
            else:
                done["finished" if result.get("status") == "ok" else "failed"] += 1
            process_time += result.get("process_time", 0.0)
            shown.run(done, elsewhere)
            if time.monotonic() - last_table > TABLE_INTERVAL:
                write_table(study, out)
                last_table = time.monotonic()
    shown.close()
    write_table(study, out)
    counts = study_counts(study, out)
    counts["ran_now"] = done  # run by this coordinator
    counts["done_elsewhere"] = elsewhere  # planned here, but run meanwhile by another process
    counts["process_time"] = process_time  # sum over the runs done now [s]
    return counts
