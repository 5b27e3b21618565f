"""A warm launcher of fresh task processes: ``python -m wrapper.campaign.launcher``.

Each worker thread of the local pool keeps one launcher. The launcher imports NumPy, SciPy
and the package once (but never LAMMPS or MPI), then for every job it reads on stdin (one
line of JSON: ``{"job": {...}, "timeout": seconds or null}``) forks a child that runs the
task and exits. Every run thus gets a fresh process (fresh LAMMPS and MPI state; a crash
takes only that child) without paying the interpreter start-up and imports again.

The conversation, one line each way per step::

    -> {"job": ..., "timeout": ...}       <- pid N              (the child runs)
    -> stop                               (optional: the coordinator is stopping)
                                          <- {"code": ..., "result": ..., "stderr": ..., "killed": ...}

Nothing goes through files in the temporary folder: the child writes its result and its
stderr into two unlinked temporary files the launcher opened, so a killed coordinator
leaves nothing behind. Signals: the launcher ignores SIGINT and SIGTERM (the coordinator
decides when to stop, and tells it with ``stop``) and dies with its coordinator (Linux's
parent-death signal); a child ignores SIGINT, turns SIGTERM into a clean stop (its run
folder published as interrupted, no result recorded) and gets SIGTERM when the launcher
dies. On ``stop`` or past the job's ``timeout`` plus a grace period the launcher sends
the child SIGTERM, and SIGKILL if it has not gone within :data:`KILL_AFTER` seconds.
"""

from __future__ import annotations

import json
import os
import select
import signal
import sys
import tempfile
import time
import traceback

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import wrapper.analysis.run_analysis  # noqa: E402,F401  (preload)
import wrapper.campaign.task as task  # noqa: E402
import wrapper.run.lammps.engine  # noqa: E402,F401  (preload)
from wrapper.errors import Interrupted  # noqa: E402
from wrapper.signals import set_parent_death_signal  # noqa: E402

#: Seconds past a job's timeout before the launcher stops a child that did not stop itself
#: (the task enforces its own limit between LAMMPS chunks; this is the backstop).
TIMEOUT_GRACE = 60.0
#: Seconds between SIGTERM and SIGKILL for a child asked to stop.
KILL_AFTER = 20.0
STDERR_TAIL = 4000  # characters of a child's stderr sent back


def _child(job: dict, timeout: float | None, result_fd: int, stderr_fd: int, launcher: int) -> None:
    """The fresh process: run the task, write its result, exit (never returns)."""
    code = 1
    try:
        os.dup2(stderr_fd, 2)
        # Its stdout is the answer pipe: anything the task printed would corrupt it.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        task.stop_on_sigterm()  # (SIGINT ignored: the coordinator's; SIGTERM a clean stop)
        set_parent_death_signal(signal.SIGTERM, launcher)
        result = task.execute(job, timeout=timeout)
        with os.fdopen(os.dup(result_fd), "w", encoding="utf-8") as fh:
            fh.write(json.dumps(result, default=str))
        code = 0
    except Interrupted as exc:
        code = exc.exit_code
    except BaseException:  # the traceback is the evidence: it goes back with the answer
        traceback.print_exc()
        code = 1
    finally:
        try:
            sys.stderr.flush()
        finally:
            os._exit(code)


def _read_text(fd: int) -> str:
    """All a child wrote into the temporary file ``fd``."""
    os.lseek(fd, 0, os.SEEK_SET)
    data = b""
    while chunk := os.read(fd, 1 << 16):
        data += chunk
    return data.decode("utf-8", errors="replace")


class _Lines:
    """Lines from a file descriptor, unbuffered, so that ``select`` on it tells the truth
    (a buffered reader may already hold the ``stop`` line that select no longer sees)."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.buffer = b""
        self.eof = False

    def readline(self, wait: float | None = None) -> str | None:
        """The next line ('' at EOF); None if none came within ``wait`` seconds
        (``wait`` None: block)."""
        deadline = None if wait is None else time.monotonic() + wait
        while b"\n" not in self.buffer and not self.eof:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select([self.fd], [], [], left)
            if not ready:
                return None
            chunk = os.read(self.fd, 1 << 16)
            if not chunk:
                self.eof = True
            self.buffer += chunk
        if b"\n" in self.buffer:
            line, self.buffer = self.buffer.split(b"\n", 1)
            return line.decode("utf-8") + "\n"
        line, self.buffer = self.buffer, b""
        return line.decode("utf-8")


def _wait(pid: int, timeout: float | None, stdin: _Lines) -> tuple[int, str | None]:
    """Wait for the child; stop it on ``stop`` from the coordinator or past its time.

    Returns its exit code (as ``os.waitstatus_to_exitcode``) and why it was stopped
    (``"stop"``, ``"timeout"`` or None)."""
    started = time.monotonic()
    why: str | None = None
    term_sent: float | None = None
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status), why
        now = time.monotonic()
        if why is None and timeout is not None and now - started > timeout + TIMEOUT_GRACE:
            why = "timeout"
        if why is None:
            line = stdin.readline(wait=0.05)
            if line is not None and (not line or line.strip() == "stop"):
                why = "stop"  # (EOF: the coordinator is gone)
        else:
            time.sleep(0.05)
        if why is not None and term_sent is None:
            os.kill(pid, signal.SIGTERM)
            term_sent = now
        if term_sent is not None and now - term_sent > KILL_AFTER:
            os.kill(pid, signal.SIGKILL)
            term_sent = float("inf")


def serve(stdin_fd: int = 0, stdout=sys.stdout) -> None:
    stdin = _Lines(stdin_fd)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    set_parent_death_signal(signal.SIGKILL)
    stdout.write("ready\n")
    stdout.flush()
    stopped = False
    while True:
        line = stdin.readline()
        if not line:
            return
        line = line.strip()
        if line == "stop":
            stopped = True  # no new jobs once the coordinator is stopping
            continue
        try:
            request = json.loads(line)
        except json.JSONDecodeError:
            continue
        if stopped:
            stdout.write(json.dumps({"code": None, "result": None, "stderr": "", "killed": "stop"}) + "\n")
            stdout.flush()
            continue
        launcher = os.getpid()
        result_file = tempfile.TemporaryFile()
        stderr_file = tempfile.TemporaryFile()
        try:
            pid = os.fork()
            if pid == 0:
                _child(request["job"], request.get("timeout"), result_file.fileno(), stderr_file.fileno(), launcher)
            stdout.write(f"pid {pid}\n")
            stdout.flush()
            code, why = _wait(pid, request.get("timeout"), stdin)
            stopped = stopped or why == "stop"
            text = _read_text(result_file.fileno()) if code == 0 else ""
            answer = {"code": code, "result": json.loads(text) if text else None,
                      "stderr": _read_text(stderr_file.fileno())[-STDERR_TAIL:], "killed": why}
        finally:
            result_file.close()
            stderr_file.close()
        try:
            stdout.write(json.dumps(answer) + "\n")
            stdout.flush()
        except BrokenPipeError:  # the coordinator is gone
            return


if __name__ == "__main__":
    serve()
