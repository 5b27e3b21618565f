"""A warm launcher of fresh task processes: ``python -m wrapper.campaign.launcher``.

Each worker thread of the local pool keeps one launcher. The launcher imports NumPy, SciPy
and the package once (but never LAMMPS or MPI), then for every request on stdin
(``JOB.json RESULT.json``) forks a child that runs the task and exits; it answers with the
child's exit status on stdout. Every run thus gets a fresh process (fresh LAMMPS and MPI
state; a crash takes only that child) without paying the interpreter start-up and imports
again.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import wrapper.analysis.run_analysis  # noqa: E402,F401  (preload)
import wrapper.campaign.task as task  # noqa: E402
import wrapper.run.lammps.compress  # noqa: E402,F401  (preload)


def serve(stdin=sys.stdin, stdout=sys.stdout) -> None:
    stdout.write("ready\n")
    stdout.flush()
    for line in stdin:
        parts = line.split()
        if len(parts) != 2:
            continue
        pid = os.fork()
        if pid == 0:  # the fresh process
            code = 1
            # Its stdout is the answer pipe: anything the task printed would corrupt it.
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            try:
                code = task.main(parts)
            finally:
                os._exit(code)
        _, status = os.waitpid(pid, 0)
        stdout.write(f"{os.waitstatus_to_exitcode(status)}\n")
        stdout.flush()


if __name__ == "__main__":
    serve()
