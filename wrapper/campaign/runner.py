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
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wrapper.campaign.study import MAX_RUNS, PlannedAgglomerate, PlannedRun, Study
from wrapper.campaign.store import STUDY_JSON, clean_stale, read_result, record_result, result_stamp
from wrapper.campaign.table import write_table
from wrapper.campaign.task import run_identity
from wrapper.errors import DataError, Interrupted, ParameterError
from wrapper.fileio import json_text, write_text_atomic
from wrapper.identity import code_identity, identity_differences
from wrapper.progress import LineProgress, progress_mode
from wrapper.signals import stop_signals_raise

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["execute_in_subprocess", "load_study", "read_result", "run_study", "study_counts", "study_results"]

TABLE_INTERVAL = 5.0  # s between rewrites of the study table while running
#: Seconds a stopping coordinator waits for its running tasks (each is sent SIGTERM, and
#: SIGKILL by its launcher 20 s later) before it gives up on them.
STOP_WAIT = 40.0
#: A task that ended by one of these signals (or with 128 + it) was asked to stop: its run
#: is left for the next start, not recorded as failed.
STOP_CODES = {-signal.SIGTERM, -signal.SIGINT, -signal.SIGHUP, 128 + signal.SIGTERM, 128 + signal.SIGINT,
              128 + signal.SIGHUP}


class _Launcher:
    """One warm launcher process (``wrapper.campaign.launcher``) per worker thread."""

    def __init__(self) -> None:
        env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
        self.proc = subprocess.Popen([sys.executable, "-m", "wrapper.campaign.launcher"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env)
        if self.proc.stdout.readline().strip() != "ready":
            raise RuntimeError("the task launcher did not start")

    def run(self, job: dict[str, Any], timeout: float | None) -> dict[str, Any]:
        """Send the job; the launcher's answer (``code``, ``result``, ``stderr``, ``killed``)."""
        self.proc.stdin.write(json.dumps({"job": job, "timeout": timeout}) + "\n")
        self.proc.stdin.flush()
        while True:
            answer = self.proc.stdout.readline()
            if not answer:
                raise RuntimeError("the task launcher died")
            if not answer.startswith("pid "):
                return json.loads(answer)

    def stop(self) -> None:
        """Ask the launcher to stop its child (if any) and take no more jobs."""
        with contextlib.suppress(OSError, ValueError):
            self.proc.stdin.write("stop\n")
            self.proc.stdin.flush()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.proc.stdin.close()
            self.proc.wait(timeout=10)
        if self.proc.poll() is None:
            self.proc.kill()


_local = threading.local()
_launchers: list[_Launcher] = []
_launchers_lock = threading.Lock()
#: Set while a coordinator of this process is stopping: no task starts any more.
_stopping = threading.Event()


def _run_fresh(job: dict[str, Any], warm: bool, timeout: float | None) -> dict[str, Any]:
    """Run the task in a fresh process: forked by this thread's launcher if ``warm``, else a
    new interpreter (``python -m wrapper.campaign.task``). The answer as the launcher's."""
    if warm:
        for _ in range(2):  # a dead launcher is replaced once
            if _stopping.is_set():
                return {"code": None, "result": None, "stderr": "", "killed": "stop"}
            launcher = getattr(_local, "launcher", None)
            try:
                if launcher is None:
                    launcher = _local.launcher = _Launcher()
                    with _launchers_lock:
                        _launchers.append(launcher)
                return launcher.run(job, timeout)
            except (RuntimeError, OSError, ValueError):
                _local.launcher = None
        return {"code": None, "result": None, "stderr": "", "killed": None, "error": "the task launcher died twice"}
    fd, job_path = tempfile.mkstemp(suffix=".json", prefix="coreshell-job-")
    with os.fdopen(fd, "w") as fh:
        json.dump(job, fh)
    result_path = job_path[:-5] + ".result.json"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "wrapper.campaign.task", job_path, result_path]
    if timeout:
        cmd.append(repr(float(timeout)))
    killed = None
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        try:
            _, stderr = proc.communicate(timeout=None if not timeout else timeout + 60.0)
        except subprocess.TimeoutExpired:  # the task did not stop itself: the backstop
            killed = "timeout"
            proc.terminate()
            try:
                _, stderr = proc.communicate(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                _, stderr = proc.communicate()
        result = None
        if proc.returncode == 0 and os.path.exists(result_path):
            result = json.loads(Path(result_path).read_text())
        return {"code": proc.returncode, "result": result, "stderr": stderr or "", "killed": killed}
    finally:
        for path in (job_path, result_path):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)


def stop_launchers() -> None:
    """Stop every task this process's pool runs (SIGTERM to each, through its launcher)."""
    _stopping.set()
    with _launchers_lock:
        for launcher in _launchers:
            launcher.stop()


def close_launchers() -> None:
    with _launchers_lock:
        while _launchers:
            _launchers.pop().close()


def execute_in_subprocess(job: dict[str, Any], warm: bool = False, timeout: float | None = None) -> dict[str, Any]:
    """Run one task in a fresh process and return its result (locally or on a worker).

    ``warm``: fork it from this thread's launcher (the local pool); otherwise start a new
    interpreter (Dask workers). ``timeout``: the run's wall-time limit [s] (None: none).
    A task stopped by a signal returns ``{"status": "interrupted"}`` and records nothing
    (the next start runs it); a task process that died otherwise is recorded as failed
    with the last lines of its stderr (a traceback, a crash).
    """
    started = time.perf_counter()
    answer = _run_fresh(job, warm, timeout)
    elapsed = time.perf_counter() - started
    code, result = answer.get("code"), answer.get("result")
    if code == 0 and isinstance(result, dict):
        result["process_time"] = elapsed  # the task's fresh process, start to end [s]
        return result
    if answer.get("killed") == "stop" or code in STOP_CODES:
        return {"status": "interrupted", "error": "stopped by a signal before it finished"}
    if answer.get("killed") == "timeout":
        error = f"the task exceeded its time limit of {timeout:g} s by more than a minute and was killed"
    elif code is None:
        error = answer.get("error", "the task process could not be started")
    elif code < 0:
        error = f"task process killed by {_signal_name(-code)}"
    else:
        error = f"task process exited with code {code}"
    result = {"status": "failed", "error": error, "log_tail": (answer.get("stderr") or "")[-3000:]}
    if job["kind"] == "run":
        # The process died before it could record itself (e.g. a crash inside LAMMPS);
        # recorded unless another process works on the run or has recorded it meanwhile.
        record_result(Path(job["folder"]), {**result, "run_id": job["run_id"], "direction": job["direction"],
                                            "model": run_identity(Path(job["agglomerate_folder"]))},
                      job.get("seen"))
    return result


def _signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _agglomerate_job(out: Path, agg: PlannedAgglomerate, study: Study, regenerate: bool = False) -> dict[str, Any]:
    kind = "model" if study.model is not None else "parameters"
    packing = agg.packing if agg.packing is not None else study.packing
    network = agg.network if agg.network is not None else study.network
    return {"kind": "agglomerate", "folder": str(out / agg.folder), kind: agg.parameters.to_dict(),
            "packing": packing.to_dict(), "network": network.to_dict(), "seed": agg.seed,
            **({"regenerate": True} if regenerate else {})}


def _run_job(out: Path, run: PlannedRun, study: Study, seen: str | None, rerun: bool = False) -> dict[str, Any]:
    simulation = run.simulation if run.simulation is not None else study.simulation
    return {"kind": "run", "run_id": run.run_id, "folder": str(out / run.folder),
            "agglomerate_folder": str(out / run.agglomerate.folder), "test": study.test,
            "simulation": simulation.to_dict(), "direction": list(run.direction), "seen": seen,
            **({"rerun": True} if rerun else {})}


class _Executor:
    """The local pool or a Dask cluster behind one face: ``submit(job)``, ``as_completed``,
    and ``stop()`` (cancel what has not started, stop what runs)."""

    def __init__(self, workers: int, scheduler: Any, timeout: float | None) -> None:
        self.timeout = timeout
        self.client = self.pool = None
        self.own_client = False
        if scheduler is None:
            _stopping.clear()
            self.pool = cf.ThreadPoolExecutor(max_workers=workers)
            self.as_completed = cf.as_completed
            return
        try:
            from distributed import Client, as_completed
        except ImportError:  # pragma: no cover - distributed is a dependency
            raise ParameterError("--scheduler needs the 'distributed' package") from None
        self.client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
        self.own_client = self.client is not scheduler
        self.as_completed = as_completed
        self.futures: list[Any] = []

    def submit(self, job: dict[str, Any]) -> Any:
        if self.pool is not None:
            return self.pool.submit(execute_in_subprocess, job, True, self.timeout)
        fut = self.client.submit(execute_in_subprocess, job, False, self.timeout, pure=False)
        self.futures.append(fut)
        return fut

    def stop(self) -> None:
        """Cancel the queued tasks and stop the running ones. Locally each running task gets
        SIGTERM and publishes its run folder as interrupted; a Dask worker cannot stop a
        task at work, which then finishes and records its result."""
        if self.pool is not None:
            stop_launchers()
            self.pool.shutdown(wait=False, cancel_futures=True)
            return
        with contextlib.suppress(Exception):
            self.client.cancel([f for f in self.futures if not f.done()])

    def close(self, wait: bool = True) -> None:
        if self.pool is not None:
            if wait:
                self.pool.shutdown(wait=True)
            else:  # stopping: the tasks were told to stop; wait a bounded time for them
                deadline = time.monotonic() + STOP_WAIT
                for thread in list(getattr(self.pool, "_threads", ())):
                    thread.join(max(0.0, deadline - time.monotonic()))
            close_launchers()
            _stopping.clear()
        elif self.own_client:
            with contextlib.suppress(Exception):
                self.client.close()


def _lost_task(fut: Any) -> dict[str, Any]:
    """The result of a future whose task did not come back (a Dask ``KilledWorker``: the
    worker died under it, or a cancelled one): a failed task, not a stopped study."""
    try:
        return fut.result()
    except cf.CancelledError:
        raise
    except Exception as exc:  # KilledWorker, CommClosedError, ... (not KeyboardInterrupt)
        return {"status": "failed", "error": f"the task was lost: {type(exc).__name__}: {exc}", "lost": True}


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
    try:
        return Study.from_dict(json.loads(path.read_text(encoding="utf-8")))
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise DataError(f"{path} is unreadable ({type(exc).__name__}: {exc}): not a study folder this code can "
                        "read") from None


def study_results(out: str | Path) -> "pd.DataFrame":
    """The table of a study folder, rebuilt from the results on disk: one row per
    finished or failed run (``status`` ok or failed; missing runs have none), the columns of ``results.csv`` (SI units:
    ``breakage_energy`` [J], ``breakage_force`` [N], deformations as fractions of the
    agglomerate's height). Read-only: safe while the study runs."""
    from wrapper.campaign.table import study_table

    return study_table(load_study(out), Path(out))


def check_study_folder(out_dir: str | Path, study: Study) -> Path:
    """The absolute study folder ``out_dir`` if ``study`` may run there, else ParameterError.

    A study goes into a new or empty folder, or into a folder of the same study (to resume
    it, or to run more or fewer of its agglomerates, directions or values): not into a
    folder that holds other files (an agglomerate or run folder, a project), and not into a
    folder of the same study with other settings, whose table would silently change."""
    if not str(out_dir).strip():
        raise ParameterError("the study folder (--out) must not be empty")
    out = Path(out_dir).resolve()
    if out.exists() and not out.is_dir():
        raise ParameterError(f"{out_dir} exists and is not a folder")
    if not out.is_dir() or not any(out.iterdir()):
        return out
    if not (out / STUDY_JSON).is_file():
        if (out / "summary.json").is_file() and (out / "particles.csv").is_file():
            what = "an agglomerate folder"
        elif (out / "run.json").is_file():
            what = "a run folder"
        else:
            names = sorted(p.name for p in out.iterdir())
            what = f"a folder with other files ({', '.join(names[:3])}{', ...' if len(names) > 3 else ''})"
        raise ParameterError(f"{out_dir} is {what}, not a study folder: a study goes into a new folder or one of "
                             "its own")
    old = load_study(out)  # (an unreadable study.json: one DataError line)
    differences = study_differences(old, study)
    if differences:
        shown = "; ".join(differences[:4]) + (f"; and {len(differences) - 4} more" if len(differences) > 4 else "")
        raise ParameterError(f"{out_dir} holds study {old.name!r} run with other settings ({shown}): "
                             "run this one into a new folder")
    return out


#: What a study may change between two starts in one folder: how much of it runs.
SCALE_KEYS = ("agglomerates", "direction_subset", "selected")


def study_differences(old: Study, new: Study) -> list[str]:
    """``path: old -> new`` for every setting in which ``new`` differs from ``old``,
    beyond its scale (agglomerates, the subset of directions and of swept values)."""
    a = {k: v for k, v in old.to_dict().items() if k not in SCALE_KEYS}
    b = {k: v for k, v in new.to_dict().items() if k not in SCALE_KEYS}
    for d in (a, b):  # a sensitivity study's trajectories are its scale too (nested designs)
        if isinstance(d.get("sensitivity"), dict):
            d["sensitivity"] = {k: v for k, v in d["sensitivity"].items() if k != "trajectories"}
    out: list[str] = []

    def walk(x: Any, y: Any, path: str) -> None:
        if isinstance(x, dict) and isinstance(y, dict):
            for key in sorted(set(x) | set(y)):
                walk(x.get(key, "(unset)"), y.get(key, "(unset)"), f"{path}.{key}" if path else key)
        elif json.dumps(x, sort_keys=True) != json.dumps(y, sort_keys=True):
            out.append(f"{path}: {json.dumps(x)} -> {json.dumps(y)}")

    walk(a, b, "")
    return out


def stale_items(study: Study, out: Path, runs: list[PlannedRun] | None = None) -> dict[str, Any]:
    """The results and agglomerates of a study folder made by other code than this
    process's (:mod:`wrapper.identity`): ``runs`` (run id -> the parts that differ),
    ``agglomerates`` (key -> parts), and ``by_part`` (part -> number of runs)."""
    from wrapper.campaign.task import read_generator_identity

    current = code_identity()
    runs = study.run_plan() if runs is None else runs
    stale_runs: dict[str, list[str]] = {}
    stale_aggs: dict[str, list[str]] = {}
    checked: set[str] = set()
    for run in runs:
        agg = run.agglomerate
        if agg.key not in checked:
            checked.add(agg.key)
            if (out / agg.folder / "summary.json").is_file():
                recorded = read_generator_identity(out / agg.folder)
                if recorded != current["generator"]:
                    stale_aggs[agg.key] = ["unrecorded" if recorded is None else "generator"]
        result = read_result(out / run.folder)
        if result is not None:
            parts = identity_differences(result.get("model"), current)
            if parts:
                stale_runs[run.run_id] = parts
    by_part: dict[str, int] = {}
    for parts in stale_runs.values():
        for part in parts:
            by_part[part] = by_part.get(part, 0) + 1
    return {"runs": stale_runs, "agglomerates": stale_aggs, "by_part": by_part}


def _stale_message(out_dir: Any, stale: dict[str, Any], planned: int) -> str:
    parts = ", ".join(f"{n} {'made by code that recorded no identity' if part == 'unrecorded' else f'with other {part} code'}"
                      for part, n in sorted(stale["by_part"].items()))
    aggs = len(stale["agglomerates"])
    text = f"{out_dir}: {len(stale['runs'])} of {planned} runs were made by other code than this ({parts})"
    if aggs:
        text += f", and {aggs} agglomerates by another generator"
    hint = ""
    if set(stale["by_part"]) == {"analysis"} and not aggs:
        hint = " (`coreshell study reanalyze` updates runs whose analysis alone differs)"
    return text + "; --rerun-stale runs them again, --accept-stale keeps them in the table" + hint


def _needs_plugin(study: Study, runs: list[PlannedRun]) -> bool:
    """Whether the planned LAMMPS runs load the compiled MUSEN models (``wrapper.run.lammps.deck``)."""
    sims = {run.simulation if run.simulation is not None else study.simulation for run in runs}
    return any(s.compression.engine == "lammps" and (s.binder.bond_model == "musen/elastic"
                                                      or s.contact.rolling_model == "musen/rolling") for s in sims)


def _check_run_options(workers: int | None, rerun_stale: bool, accept_stale: bool,
                       run_timeout: float | None) -> tuple[int, float | None]:
    """The worker count (default: the CPU count) and the run time limit [s], checked."""
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise ParameterError("workers must be >= 1")
    if rerun_stale and accept_stale:
        raise ParameterError("--rerun-stale and --accept-stale exclude each other")
    if run_timeout is not None:
        if isinstance(run_timeout, bool) or not isinstance(run_timeout, (int, float)) or not run_timeout > 0 \
                or not math.isfinite(run_timeout):
            raise ParameterError(f"the run time limit must be a positive number of seconds, got {run_timeout!r}")
        run_timeout = float(run_timeout)
    return workers, run_timeout


@dataclasses.dataclass
class _Work:
    """What a start of a study has to do: the runs (``todo``, with the stamp of each one's
    result when planned, ``seen``), those whose result of other code is to be replaced
    (``rerun_ids``), the agglomerates to generate (``agglomerates``) and to regenerate
    (``regenerate``: made by another generator)."""

    todo: list[PlannedRun]
    seen: dict[str, str | None]
    rerun_ids: set[str]
    regenerate: set[str]
    agglomerates: list[PlannedAgglomerate]


def _plan_work(out: Path, runs: list[PlannedRun], stale: dict[str, Any], retry_failed: bool,
               rerun_stale: bool) -> _Work:
    regenerate = set(stale["agglomerates"]) if rerun_stale else set()
    # Runs whose result of other code is to be replaced (the task would otherwise keep it).
    rerun_ids = {run.run_id for run in runs if run.run_id in stale["runs"] or run.agglomerate.key in regenerate} \
        if rerun_stale else set()
    todo = []
    seen: dict[str, str | None] = {}  # run id -> stamp of its result when planned
    for run in runs:
        stamp = result_stamp(out / run.folder)
        result = None if stamp is None else read_result(out / run.folder)
        if result is None or (retry_failed and result.get("status") != "ok") or run.run_id in rerun_ids:
            todo.append(run)
            seen[run.run_id] = stamp
    needed = {run.agglomerate.key: run.agglomerate for run in todo}
    agglomerates = [a for a in needed.values()
                    if a.key in regenerate or not (out / a.folder / "summary.json").exists()]
    return _Work(todo, seen, rerun_ids, regenerate, agglomerates)


@dataclasses.dataclass
class _Tally:
    """The runs of a start: done by this coordinator (finished, failed, interrupted by a
    stop), done meanwhile by another process, and their process time [s]."""

    done: dict[str, int] = dataclasses.field(default_factory=lambda: {"finished": 0, "failed": 0, "interrupted": 0})
    elsewhere: int = 0
    process_time: float = 0.0


def _generate_agglomerates(executor: "_Executor", out: Path, study: Study, work: _Work,
                           shown: "_StudyProgress") -> tuple[dict[str, str], set[str]]:
    """Generate the agglomerates of ``work``; return those that failed (key -> error) and
    those whose task was stopped (their runs wait for the next start)."""
    failed: dict[str, str] = {}
    unbuilt: set[str] = set()
    futures = {executor.submit(_agglomerate_job(out, a, study, regenerate=a.key in work.regenerate)): a
               for a in work.agglomerates}
    for k, fut in enumerate(executor.as_completed(list(futures)), 1):
        result = _lost_task(fut)
        if result.get("status") == "interrupted":
            unbuilt.add(futures[fut].key)
            continue
        if result.get("status") != "ok":
            failed[futures[fut].key] = result.get("error", "agglomerate generation failed")
        shown.agglomerate(k, len(futures))
    return failed, unbuilt


def _run_runs(executor: "_Executor", out: Path, study: Study, work: _Work, failed_aggs: dict[str, str],
              unbuilt: set[str], shown: "_StudyProgress", tally: _Tally) -> None:
    """Run the runs of ``work`` (a run of a failed agglomerate is recorded failed, one of a
    stopped agglomerate waits), counting them in ``tally``; the table is written every
    ``TABLE_INTERVAL`` seconds meanwhile."""
    done = tally.done
    run_futures = {}
    for run in work.todo:
        if run.agglomerate.key in unbuilt:
            done["interrupted"] += 1
            continue
        if run.agglomerate.key in failed_aggs:
            result = {"status": "failed", "run_id": run.run_id, "direction": list(run.direction),
                      "error": f"agglomerate not generated: {failed_aggs[run.agglomerate.key]}",
                      "model": run_identity(out / run.agglomerate.folder)}
            if record_result(out / run.folder, result, work.seen[run.run_id]):
                done["failed"] += 1
            else:
                tally.elsewhere += 1
            shown.run(done, tally.elsewhere)
            continue
        job = _run_job(out, run, study, work.seen[run.run_id], run.run_id in work.rerun_ids)
        run_futures[executor.submit(job)] = run
    last_table = time.monotonic()
    for fut in executor.as_completed(list(run_futures)):
        result = _lost_task(fut)
        run = run_futures[fut]
        if result.pop("unrecorded", False) or result.pop("lost", False):
            # The worker could not write it (it does not see the study folder, or it
            # died under the task): the coordinator records the failure, so the
            # table shows it and --retry-failed runs it again.
            record_result(out / run.folder, {**result, "run_id": run.run_id, "direction": list(run.direction),
                                             "model": run_identity(out / run.agglomerate.folder)},
                          work.seen[run.run_id])
        if result.get("status") == "interrupted":
            done["interrupted"] += 1
            continue
        if result.get("found"):
            tally.elsewhere += 1
        else:
            done["finished" if result.get("status") == "ok" else "failed"] += 1
        tally.process_time += result.get("process_time", 0.0)
        shown.run(done, tally.elsewhere)
        if time.monotonic() - last_table > TABLE_INTERVAL:
            write_table(study, out)
            last_table = time.monotonic()


def run_study(
    study: Study,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool | str | None = None,
    retry_failed: bool = False,
    rerun_stale: bool = False,
    accept_stale: bool = False,
    run_timeout: float | None = None,
    max_runs: int = MAX_RUNS,
) -> dict[str, Any]:
    """Run every missing task of ``study`` into ``out_dir``; return the final counts.

    ``workers``: processes of the local pool (default: the CPU count). ``scheduler``: the
    address of a Dask scheduler (``tcp://host:8786``) or a ``distributed.Client``.
    ``progress``: a bar on a terminal, a line per finished run without one (the default,
    ``None``), or nothing (``False``); see :mod:`wrapper.progress`.

    ``retry_failed``: run the failed runs again. Results made by other code than this
    (:mod:`wrapper.identity`) are refused (ParameterError, nothing written) unless
    ``rerun_stale`` (run them again, regenerating agglomerates of another generator) or
    ``accept_stale`` (keep them). ``run_timeout``: wall-time limit of one run [s]; a run
    past it is stopped and recorded as failed. ``max_runs``: refuse a larger study
    (:data:`~wrapper.campaign.study.MAX_RUNS`) before planning it.

    SIGINT, SIGTERM and SIGHUP (in the main thread) stop the study within seconds: queued
    tasks are cancelled, running ones stopped (their folders published as interrupted, no
    result recorded), the table written; then :class:`~wrapper.errors.Interrupted` is
    raised (its message says what was kept). The next start runs what is missing.
    """
    workers, run_timeout = _check_run_options(workers, rerun_stale, accept_stale, run_timeout)
    study.check_size(max_runs)
    # Absolute: every path in a job means the same on every worker, wherever it started.
    out = check_study_folder(out_dir, study)
    runs = study.run_plan()
    if scheduler is None and _needs_plugin(study, runs):
        # Built (or found and verified) now: a cache that cannot hold it is one line and exit
        # 2 before anything is written, not every run failing with the same error.
        from wrapper.run.lammps.plugin_build import plugin_library

        plugin_library()
    stale = stale_items(study, out, runs) if (out / STUDY_JSON).is_file() else {"runs": {}, "agglomerates": {},
                                                                                  "by_part": {}}
    if (stale["runs"] or stale["agglomerates"]) and not (rerun_stale or accept_stale):
        raise ParameterError(_stale_message(out_dir, stale, len(runs)))
    out.mkdir(parents=True, exist_ok=True)
    (out / "agglomerates").mkdir(exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    write_text_atomic(out / STUDY_JSON, json_text(study.to_dict()))
    clean_stale(out)

    work = _plan_work(out, runs, stale, retry_failed, rerun_stale)
    tally = _Tally()
    shown = _StudyProgress(len(work.todo), progress)
    stopped_by: int | None = None
    with stop_signals_raise():
        executor = _Executor(workers, scheduler, run_timeout)
        try:
            failed_aggs, unbuilt = _generate_agglomerates(executor, out, study, work, shown)
            _run_runs(executor, out, study, work, failed_aggs, unbuilt, shown, tally)
        except KeyboardInterrupt as exc:  # (Interrupted: SIGINT, SIGTERM, SIGHUP)
            stopped_by = getattr(exc, "signum", signal.SIGINT)
            executor.stop()
        finally:
            executor.close(wait=stopped_by is None)
            shown.close()
        write_table(study, out)
    counts = study_counts(study, out)
    counts["ran_now"] = {k: v for k, v in tally.done.items() if k != "interrupted"}  # run by this coordinator
    counts["interrupted"] = tally.done["interrupted"]  # stopped by a signal: left for the next start
    counts["done_elsewhere"] = tally.elsewhere  # planned here, but run meanwhile by another process
    counts["process_time"] = tally.process_time  # sum over the runs done now [s]
    counts["stale_kept"] = 0 if rerun_stale else len(stale["runs"])
    if stopped_by is not None:
        name = signal.Signals(stopped_by).name
        raise Interrupted(stopped_by, f"study stopped by {name}: {counts['finished']} finished, {counts['failed']} "
                                      f"failed, {counts['missing']} of {counts['planned']} runs left for the next "
                                      f"start (the table {out / 'results.csv'} is written)")
    return counts
