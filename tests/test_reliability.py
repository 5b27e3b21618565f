"""Long unattended work: stop signals, model identity, study size, folder checks, evidence.

Each test is one way a long campaign meets trouble (Ctrl-C, SIGTERM at a batch system's
wall-time limit, an upgrade between two starts, a huge sweep, a wrong folder, a crash);
real signals on a real pool where it matters.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from lammps_cases import TINY_STUDY
from wrapper.campaign.runner import execute_in_subprocess, run_study, stale_items
from wrapper.campaign.study import Study
from wrapper.errors import Interrupted, ParameterError
from wrapper.identity import code_identity

TINY = TINY_STUDY.format(max_deformation=0.06)
#: Runs that take a few seconds each (six directions, to 35 %): a study still at work
#: when the signal comes.
SLOW = TINY_STUDY.format(max_deformation=0.35).replace("directions = 2", "directions = 6")


def _cli(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "wrapper.cli", *args], capture_output=True, text=True, **kwargs)


def _results(out: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in (out / "runs").glob("*/result.json")}


@pytest.fixture(scope="module")
def tiny_done(tmp_path_factory):
    base = tmp_path_factory.mktemp("reliable")
    (base / "tiny.toml").write_text(TINY)
    (base / "slow.toml").write_text(SLOW)
    out = base / "done"
    run_study(Study.from_toml(base / "tiny.toml"), out, workers=2, progress=False)
    return base, out


# ------------------------------------------------------------------ stop signals
def _start_and_signal(toml: Path, out: Path, signum: int, to_group: bool, tmpdir: Path) -> tuple:
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    # A terminal's foreground process has SIGINT at its default (a shell's background job
    # ignores it, and the tool leaves an ignored signal ignored).
    proc = subprocess.Popen([sys.executable, "-m", "wrapper.cli", "study", "run", str(toml), "--out", str(out),
                             "--workers", "2", "--quiet"], start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "runs").glob("*/result.json"))) < 2:
        time.sleep(0.05)
    time.sleep(0.3)  # two runs at work
    sent = time.monotonic()
    if to_group:  # Ctrl-C on a terminal: every process of the foreground group gets it
        os.killpg(proc.pid, signum)
    else:  # SLURM's scancel / a wall-time limit: the coordinator
        os.kill(proc.pid, signum)
    stdout, stderr = proc.communicate(timeout=120)
    return proc.returncode, stdout, stderr, time.monotonic() - sent


@pytest.mark.parametrize("signum, to_group, code", [(signal.SIGINT, True, 130), (signal.SIGTERM, False, 143)],
                         ids=["ctrl-c-group", "sigterm-coordinator"])
def test_a_stop_signal_stops_the_study_and_the_next_start_resumes(tiny_done, tmp_path, signum, to_group, code):
    base, _ = tiny_done
    out = tmp_path / "study"
    rc, stdout, stderr, took = _start_and_signal(base / "slow.toml", out, signum, to_group, tmp_path)
    assert rc == code, stderr
    assert took < 15, took  # within seconds, not after the queued runs
    assert stderr.count("\n") == 1 and "Traceback" not in stderr, stderr
    assert f"study stopped by {signal.Signals(signum).name}" in stderr and "left for the next start" in stderr
    results = _results(out)
    assert 2 <= len(results) < 12 and all(r["status"] == "ok" for r in results.values())
    # The table is written, with what finished.
    assert len(pd.read_csv(out / "results.csv")) == len(results)
    # A run stopped in LAMMPS is published as interrupted (with its log, if LAMMPS had
    # started one), not as failed; one stopped in its analysis has no result either. No
    # stage folder is left.
    for run_json in (out / "runs").glob("*/run.json"):
        if json.loads(run_json.read_text())["status"] == "interrupted":
            assert not (run_json.parent / "result.json").exists()
    assert not [p for p in (out / "runs").iterdir() if p.name.endswith((".tmp", ".old"))]
    # No process of the study is left, no job file in the temporary folder.
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("coreshell-job-")]
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert str(out) not in ps
    # The next start runs exactly what is missing.
    counts = run_study(Study.from_toml(base / "slow.toml"), out, workers=2, progress=False)
    assert counts["finished"] == 12 and counts["ran_now"]["finished"] == 12 - len(results)
    assert all(r["status"] == "ok" for r in _results(out).values())


def test_sigkill_of_the_coordinator_leaves_no_task_running(tiny_done, tmp_path):
    base, _ = tiny_done
    out = tmp_path / "study"
    proc = subprocess.Popen([sys.executable, "-m", "wrapper.cli", "study", "run", str(base / "slow.toml"), "--out",
                             str(out), "--workers", "2", "--quiet"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "runs").glob("*/result.json")):
        time.sleep(0.05)
    time.sleep(0.3)
    proc.kill()  # the coordinator alone: its launchers and their tasks die with it
    proc.wait()
    deadline = time.time() + 30
    while time.time() < deadline and str(out) in subprocess.run(["ps", "-eo", "args"], capture_output=True,
                                                                 text=True).stdout:
        time.sleep(0.2)
    pids = subprocess.run(["pgrep", "-f", "wrapper.campaign.launcher"], capture_output=True, text=True).stdout.split()
    parents = {pid: Path(f"/proc/{pid}/stat").read_text().split()[3] for pid in pids if Path(f"/proc/{pid}").exists()}
    assert str(proc.pid) not in parents.values()  # no orphaned launcher of this coordinator
    counts = run_study(Study.from_toml(base / "slow.toml"), out, workers=2, progress=False)
    assert counts["finished"] == 12 and counts["missing"] == 0


def test_a_run_past_its_time_limit_is_recorded_failed_with_its_log(tiny_done, tmp_path):
    base, _ = tiny_done
    slow = tomllib.loads(SLOW)
    slow["study"]["directions"] = 1
    slow["agglomerate"]["core_mixing"] = [0.3]
    slow["compression"]["speed"] = 0.5  # ~4x the steps of the fixture's runs
    counts = run_study(Study.from_mapping(slow), tmp_path / "s", workers=1, progress=False, run_timeout=0.5)
    assert counts["failed"] == 1
    (result,) = _results(tmp_path / "s").values()
    assert result["status"] == "failed" and "time limit of 0.5 s" in result["error"]
    assert "Loop time" in result["log_tail"]  # the LAMMPS log's last lines
    run_dir = next(p for p in (tmp_path / "s" / "runs").iterdir() if p.is_dir())
    record = json.loads((run_dir / "run.json").read_text())
    assert record["status"] == "failed" and (run_dir / "log.lammps").is_file()
    with pytest.raises(ParameterError, match="positive number"):
        run_study(Study.from_mapping(slow), tmp_path / "t", run_timeout=-1)


def test_a_task_that_dies_of_an_unexpected_error_sends_its_traceback(tiny_done, tmp_path):
    # A job the task cannot even start on (here: a simulation record that does not
    # validate, read before the run's own error handling): the launcher's child must not
    # swallow the traceback.
    base, out = tiny_done
    study = Study.from_toml(base / "tiny.toml")
    run = study.run_plan()[0]
    job = {"kind": "run", "run_id": "0" * 16, "folder": str(out / "runs" / ("0" * 16)),
           "agglomerate_folder": str(out / run.agglomerate.folder), "test": "compression",
           "simulation": {"compression": {"speed": "fast"}}, "direction": [0.0, 0.0, 1.0], "seen": None}
    for warm in (True, False):
        result = execute_in_subprocess(job, warm=warm)
        assert result["status"] == "failed" and "exited with code 1" in result["error"]
        assert "Traceback" in result["log_tail"] and "speed" in result["log_tail"]
        recorded = json.loads((out / "runs" / ("0" * 16) / "result.json").read_text())
        assert recorded["status"] == "failed" and recorded["model"]["simulation"] == code_identity()["simulation"]
        (out / "runs" / ("0" * 16) / "result.json").unlink()
    from wrapper.campaign.runner import close_launchers

    close_launchers()


def test_a_lost_dask_task_is_a_failed_run_and_the_study_goes_on(tiny_done, tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    from distributed.scheduler import KilledWorker

    import wrapper.campaign.runner as runner

    base, _ = tiny_done
    study = Study.from_toml(base / "tiny.toml")
    victim = study.run_plan()[1].run_id
    real = runner.execute_in_subprocess

    class Lost(KilledWorker):  # (a real one names the scheduler's record of the dead worker)
        def __str__(self) -> str:
            return "the worker died three times under this task"

    def dies_for_one(job, warm=False, timeout=None):
        if job.get("run_id") == victim:
            raise Lost(task="run", last_worker=None, allowed_failures=3)
        return real(job, warm, timeout)

    monkeypatch.setattr(runner, "execute_in_subprocess", dies_for_one)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as c, \
            distributed.Client(c) as client:
        counts = run_study(study, tmp_path / "s", scheduler=client, progress=False)
    assert counts["finished"] == 3 and counts["failed"] == 1 and counts["missing"] == 0
    result = _results(tmp_path / "s")[victim]
    assert result["status"] == "failed" and "the task was lost: Lost" in result["error"]
    table = pd.read_csv(tmp_path / "s" / "results.csv")
    assert len(table) == 4


# ------------------------------------------------------------------ model identity
def test_results_of_other_code_are_refused_named_and_rerun_on_request(tiny_done, tmp_path, capsys):
    import shutil

    from wrapper.cli import main

    base, done = tiny_done
    out = tmp_path / "copy"
    shutil.copytree(done, out)
    results = sorted((out / "runs").glob("*/result.json"))
    for r in results:
        assert json.loads(r.read_text())["model"] == {**code_identity(),
                                                      "generator": code_identity()["generator"]}
    # Two runs made by "older code": another simulation part, and no identity at all.
    older = json.loads(results[0].read_text())
    older["model"]["simulation"] = "0123456789abcdef"
    results[0].write_text(json.dumps(older))
    unrecorded = json.loads(results[1].read_text())
    del unrecorded["model"]
    results[1].write_text(json.dumps(unrecorded))
    before = {p: p.read_bytes() for p in results}
    table_before = (out / "results.csv").read_bytes()
    assert main(["study", "run", str(base / "tiny.toml"), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "2 of 4 runs were made by other code" in err
    assert "1 with other simulation code" in err and "1 made by code that recorded no identity" in err
    assert "--rerun-stale" in err and "--accept-stale" in err
    assert before == {p: p.read_bytes() for p in results} and (out / "results.csv").read_bytes() == table_before
    assert main(["study", "status", str(out)]) == 0
    status = capsys.readouterr().out
    assert "made by other code: 2 runs" in status and code_identity()["simulation"] in status
    assert f"other code {results[0].parent.name}: simulation" in status
    assert f"other code {results[1].parent.name}: unrecorded" in status
    # Kept on request: nothing runs, the table keeps them.
    assert main(["study", "run", str(base / "tiny.toml"), "--out", str(out), "--quiet", "--accept-stale"]) == 0
    assert "2 made by other code kept" in capsys.readouterr().out
    assert before == {p: p.read_bytes() for p in results}
    # Run again on request: exactly those two.
    counts = run_study(Study.from_toml(base / "tiny.toml"), out, workers=2, progress=False, rerun_stale=True)
    assert counts["ran_now"]["finished"] == 2
    assert [p for p in results if p.read_bytes() != before[p]] == results[:2]
    assert stale_items(Study.from_toml(base / "tiny.toml"), out)["runs"] == {}


def test_agglomerates_of_another_generator_are_rebuilt_with_their_runs(tiny_done, tmp_path):
    import shutil

    base, done = tiny_done
    out = tmp_path / "copy"
    shutil.copytree(done, out)
    study = Study.from_toml(base / "tiny.toml")
    agg = study.agglomerate_plan()[0]
    (out / agg.folder / "generator.json").write_text(json.dumps({"generator": "feedfacefeedface"}))
    for run in study.run_plan():  # its runs say so too (they were made on it)
        if run.agglomerate.key == agg.key:
            path = out / run.folder / "result.json"
            result = json.loads(path.read_text())
            result["model"]["generator"] = "feedfacefeedface"
            path.write_text(json.dumps(result))
    stale = stale_items(study, out)
    assert list(stale["agglomerates"]) == [agg.key] and len(stale["runs"]) == 2
    with pytest.raises(ParameterError, match="2 agglomerates|1 agglomerates"):
        run_study(study, out, progress=False)
    counts = run_study(study, out, workers=2, progress=False, rerun_stale=True)
    assert counts["ran_now"]["finished"] == 2
    assert json.loads((out / agg.folder / "generator.json").read_text())["generator"] == code_identity()["generator"]
    assert stale_items(study, out) == {"runs": {}, "agglomerates": {}, "by_part": {}}


def test_every_run_folder_records_the_code_that_made_it(tiny_done):
    _, out = tiny_done
    for run_json in (out / "runs").glob("*/run.json"):
        record = json.loads(run_json.read_text())
        assert record["model"] == code_identity() and record["coreshell_version"] == code_identity()["version"]
    import wrapper

    assert wrapper.__version__ != "0.1.0"  # a real version, the one pyproject.toml reads
    from importlib.metadata import version

    assert version("coreshell") == wrapper.__version__


# ------------------------------------------------------------------ the study folder
def test_study_run_refuses_folders_that_are_not_its_own(tiny_done, tmp_path, capsys):
    from wrapper.cli import main

    base, done = tiny_done
    toml = str(base / "tiny.toml")
    study = Study.from_toml(toml)
    other = tmp_path / "project"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    agg = done / study.agglomerate_plan()[0].folder
    run = next(p for p in (done / "runs").iterdir() if p.is_dir())
    cases = [(other, "a folder with other files (notes.txt)"), (agg, "an agglomerate folder"), (run, "a run folder")]
    for folder, what in cases:
        listing = sorted(p.name for p in folder.iterdir())
        assert main(["study", "run", toml, "--out", str(folder), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert what in err and err.count("\n") == 1
        assert sorted(p.name for p in folder.iterdir()) == listing  # nothing written
    assert main(["study", "run", toml, "--out", "", "--quiet"]) == 2
    assert "must not be empty" in capsys.readouterr().err
    # The same study with other settings: refused, the differences named.
    table = (done / "results.csv").read_bytes()
    assert main(["study", "run", toml, "--out", str(done), "--quiet", "--set", "compression.speed=1.0",
                 "--set", "contact.friction=0.4"]) == 2
    err = capsys.readouterr().err
    assert "other settings" in err and "simulation.compression.speed: 2.0 -> 1.0" in err
    assert "simulation.contact.friction" in err
    assert (done / "results.csv").read_bytes() == table and len(pd.read_csv(done / "results.csv")) == 4
    # Its own scale may change: fewer agglomerates or directions of the same study.
    assert main(["study", "run", toml, "--out", str(done), "--quiet", "--directions", "1"]) == 0
    capsys.readouterr()
    assert main(["study", "run", toml, "--out", str(done), "--quiet"]) == 0
    assert len(pd.read_csv(done / "results.csv")) == 4


def test_more_directions_than_the_study_has_are_refused():
    table2 = Study.from_toml("table2")
    with pytest.raises(ParameterError, match="has 20 directions"):
        table2.scaled(directions=40)
    assert len(table2.scaled(agglomerates=1, select={"core_mixing": [0.3]}, directions=20).run_plan()) == 20


def test_huge_studies_are_counted_and_refused_before_planning(tmp_path, capsys):
    from wrapper.cli import main

    values = ", ".join(f"{0.5 + 1e-4 * k:.4f}" for k in range(1000))
    text = (f"[study]\nname = 'huge'\n[agglomerate]\nradius = 0.6e-3\nr_large = 0.16e-3\nr_small = 0.08e-3\n"
            f"density = [{values}]\n[compression]\nspeed = [{', '.join(str(1 + k) for k in range(1000))}]\n"
            f"max_deformation = [{', '.join(f'{0.1 + 1e-4 * k:.4f}' for k in range(1000))}]\n")
    path = tmp_path / "huge.toml"
    path.write_text(text)
    started = time.perf_counter()
    study = Study.from_toml(path)
    assert study.size() == 10**9
    assert main(["study", "run", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "plans 1,000,000,000 runs, more than the limit of 100,000" in err and "--max-runs" in err
    assert time.perf_counter() - started < 10 and not (tmp_path / "o").exists()
    # --select and the scaling count first.
    small = study.scaled(select={"density": [0.5], "compression.speed": [1, 2], "compression.max_deformation": [0.1]})
    assert small.size() == 2
    small.check_size()  # and validates what it plans
    assert len(small.run_plan()) == 2
    with pytest.raises(ParameterError, match="limit of 1"):
        run_study(small, tmp_path / "p", max_runs=1)
    assert not (tmp_path / "p").exists()


def test_reanalyze_brings_runs_of_another_analysis_up_to_date(tiny_done, tmp_path, capsys):
    import shutil

    from wrapper.campaign.reanalyze import reanalyze_study

    base, done = tiny_done
    out = tmp_path / "copy"
    shutil.copytree(done, out)
    study = Study.from_toml(base / "tiny.toml")
    for path in (out / "runs").glob("*/result.json"):
        result = json.loads(path.read_text())
        result["model"]["analysis"] = "a" * 16
        path.write_text(json.dumps(result))
    stale = stale_items(study, out)
    assert stale["by_part"] == {"analysis": 4}
    with pytest.raises(ParameterError, match="study reanalyze"):
        run_study(study, out, progress=False)
    report = reanalyze_study(out, progress=False)
    assert report["unchanged"] == 4
    assert stale_items(study, out)["runs"] == {}
    assert run_study(study, out, progress=False)["ran_now"]["finished"] == 0


# ------------------------------------------------------------------ one run's folder
def _slow_compress_cmd(agg: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "wrapper.cli", "compress", str(agg), "--out", str(out), "--speed", "0.2",
            "--quiet"]


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["sigint", "sigterm"])
def test_a_stopped_compress_keeps_its_evidence(tiny_done, tmp_path, signum, code):
    base, done = tiny_done
    agg = done / Study.from_toml(base / "tiny.toml").agglomerate_plan()[0].folder
    out = tmp_path / "run"
    proc = subprocess.Popen(_slow_compress_cmd(agg, out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 60
    while time.time() < deadline and not any((p / "log.lammps").is_file() and "Step" in (p / "log.lammps").read_text()
                                             for p in tmp_path.glob(".run.*.tmp")):
        time.sleep(0.05)
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code and stderr.count("\n") == 1 and "Traceback" not in stderr, stderr
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "interrupted" and signal.Signals(signum).name in record["error"]
    assert (out / "log.lammps").is_file() and (out / "force.txt").is_file()
    assert not list(tmp_path.glob(".run.*"))
    # analyze refuses it unless asked
    assert _cli("analyze", str(out)).returncode == 2
    assert _cli("analyze", str(out), "--partial", "--no-plot").returncode == 0


def test_the_stage_of_a_killed_compress_goes_with_the_next_run(tiny_done, tmp_path):
    base, done = tiny_done
    agg = done / Study.from_toml(base / "tiny.toml").agglomerate_plan()[0].folder
    out = tmp_path / "run"
    proc = subprocess.Popen(_slow_compress_cmd(agg, out), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and not list(tmp_path.glob(".run.*.tmp/log.lammps")):
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    (stage,) = tmp_path.glob(".run.*.tmp")
    assert json.loads((stage / "run.json").read_text())["status"] == "running"
    assert _cli("analyze", str(stage)).returncode == 2  # a stage is no finished run
    # A stage of a process that still runs is left alone (here: this one's id).
    busy = tmp_path / ".run.abcdefgh.tmp"
    busy.mkdir()
    (busy / "run.json").write_text(json.dumps({"status": "running", "stage_pid": os.getpid(),
                                               "stage_host": __import__("socket").gethostname()}))
    done_run = _cli("compress", str(agg), "--out", str(out), "--max-deformation", "0.02", "--quiet")
    assert done_run.returncode == 0, done_run.stderr
    assert not stage.exists() and busy.is_dir()


def test_a_failure_after_lammps_keeps_the_folder_and_the_traceback(tiny_done, tmp_path, monkeypatch):
    import wrapper.run.lammps.engine as lammps_engine
    from wrapper.deck.settings import SimulationSettings
    from wrapper.errors import DataError
    from wrapper.run.compress import compress

    base, done = tiny_done
    agg = done / Study.from_toml(base / "tiny.toml").agglomerate_plan()[0].folder

    def broken_csvs(stage, regions=None):
        raise DataError(f"{stage}/force.txt: something odd")

    monkeypatch.setattr(lammps_engine, "write_csvs", broken_csvs)
    settings = SimulationSettings().replace("compression", max_deformation=0.02, speed=2.0)
    with pytest.raises(DataError):
        compress(agg, tmp_path / "run", settings, progress=False)
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["status"] == "failed" and record["error"].startswith("DataError: ")
    assert "Traceback" in record["log_tail"] and "broken_csvs" in record["log_tail"]
    assert (tmp_path / "run" / "log.lammps").is_file()


def test_an_empty_force_file_on_a_full_disk_says_the_disk_is_full(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    from wrapper.errors import DataError
    from wrapper.run.outputs import FORCE_RAW, read_force_raw

    (tmp_path / FORCE_RAW).write_text("# step time displacement deformation force_top force_bottom bonds\n")
    with pytest.raises(DataError, match="holds no sample$"):
        read_force_raw(tmp_path)
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 4096, 4096))
    with pytest.raises(DataError, match=r"is full \(4,096 bytes free\)"):
        read_force_raw(tmp_path)
