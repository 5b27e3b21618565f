"""Studies on a real Dask cluster over loopback: a scheduler and worker processes started
by hand, as on a cluster (issue 26). Workers start in other working directories than the
coordinator; one is killed with SIGKILL in the middle of a study."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import tomllib
import time
from pathlib import Path

import pandas as pd
import pytest

from lammps_cases import TINY_STUDY
from wrapper.campaign.runner import run_study
from wrapper.campaign.study import Study
from wrapper.campaign.task import execute

TINY = TINY_STUDY.format(max_deformation=0.06)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-m", *args], cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.fixture
def scheduler(tmp_path):
    port = _free_port()
    proc = _start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
                   "--no-dashboard"], tmp_path)
    address = f"tcp://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        time.sleep(0.2)
    yield address
    _stop(proc)


def _worker(address: str, cwd: Path) -> subprocess.Popen:
    cwd.mkdir(parents=True, exist_ok=True)
    return _start(["distributed.cli.dask_worker", address, "--nworkers", "1", "--nthreads", "1",
                   "--no-dashboard", "--no-nanny"], cwd)


def _wait_for_workers(address: str, n: int) -> None:
    from distributed import Client

    with Client(address, timeout=60) as client:
        client.wait_for_workers(n, timeout=60)


def test_relative_study_folder_lands_where_the_coordinator_is(scheduler, tmp_path, monkeypatch):
    # The worker starts in another folder; the coordinator is given a relative --out.
    workers = [_worker(scheduler, tmp_path / "elsewhere")]
    try:
        _wait_for_workers(scheduler, 1)
        (tmp_path / "coordinator").mkdir()
        monkeypatch.chdir(tmp_path / "coordinator")
        (tmp_path / "coordinator" / "tiny.toml").write_text(TINY)
        counts = run_study(Study.from_toml("tiny.toml"), "study", scheduler=scheduler, progress=False)
    finally:
        for w in workers:
            _stop(w)
    assert counts["planned"] == 4 and counts["finished"] == 4 and counts["missing"] == 0
    table = pd.read_csv(tmp_path / "coordinator" / "study" / "results.csv")
    assert len(table) == 4 and (table.status == "ok").all()
    assert not (tmp_path / "elsewhere" / "study").exists()


def test_a_worker_that_cannot_see_the_study_folder_fails_clearly(tmp_path):
    job = {"kind": "run", "run_id": "x", "folder": str(tmp_path / "nowhere" / "runs" / "x"), "seen": None}
    result = execute(job)
    assert result["status"] == "failed" and "not visible on this worker" in result["error"]
    assert str(tmp_path / "nowhere") in result["error"]
    assert not (tmp_path / "nowhere").exists()
    relative = execute({**job, "folder": "study/runs/x"})
    assert relative["status"] == "failed" and "not an absolute path" in relative["error"]


def test_worker_killed_mid_study_every_run_once(scheduler, tmp_path):
    study = Study.from_mapping(tomllib.loads(TINY))
    study = Study.from_mapping(tomllib.loads(TINY.replace("directions = 2", "directions = 3")))  # 6 runs
    out = tmp_path / "study"
    first = _worker(scheduler, tmp_path / "w1")
    second = None
    outcome = {}
    try:
        _wait_for_workers(scheduler, 1)
        thread = threading.Thread(target=lambda: outcome.update(run_study(study, out, scheduler=scheduler,
                                                                          progress=False)))
        thread.start()
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not list((out / "runs").glob("*/result.json")):
            time.sleep(0.2)
        os.killpg(first.pid, signal.SIGKILL)  # the worker's main process and its group, mid-study
        second = _worker(scheduler, tmp_path / "w2")
        thread.join(timeout=600)
        assert not thread.is_alive()
    finally:
        for w in (first, second):
            if w is not None:
                _stop(w)
    assert outcome["planned"] == 6 and outcome["finished"] == 6
    assert outcome["failed"] == 0 and outcome["missing"] == 0
    table = pd.read_csv(out / "results.csv")
    assert len(table) == 6 and table.run_id.is_unique and (table.status == "ok").all()
    assert len(list((out / "runs").glob("*/result.json"))) == 6
