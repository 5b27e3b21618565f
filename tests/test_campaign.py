"""Studies: definition, seeds, local pool, Dask, resuming after SIGKILL, failures, report."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from lammps_cases import TINY_STUDY
from wrapper.campaign.runner import run_study
from wrapper.campaign.study import Study, shipped_studies
from wrapper.errors import ParameterError

TINY = TINY_STUDY.format(max_deformation=0.06)

COMPARED = ["run_id", "agglomerate", "agglomerate_seed", "core_mixing", "direction_x", "direction_y",
            "direction_z", "status", "broken", "peak_force", "final_deformation", "n_broken_bonds", "steps",
            "n_broken_normal", "n_broken_core_shell"]


@pytest.fixture(scope="module")
def tiny_toml(tmp_path_factory):
    path = tmp_path_factory.mktemp("study") / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def local_run(tiny_toml):
    out = tiny_toml.parent / "local"
    counts = run_study(Study.from_toml(tiny_toml), out, workers=2, progress=False)
    return out, counts


def _table(out):
    return pd.read_csv(out / "results.csv").sort_values("run_id").reset_index(drop=True)


def test_local_pool_runs_everything_once(local_run):
    out, counts = local_run
    assert counts["planned"] == 4 and counts["finished"] == 4 and counts["missing"] == 0
    table = _table(out)
    assert len(table) == 4 and table.run_id.is_unique
    assert set(table.core_mixing) == {0.3, 0.7}
    assert (table.status == "ok").all()
    parquet = pd.read_parquet(out / "results.parquet").sort_values("run_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(parquet[COMPARED], table[COMPARED], check_dtype=False)
    for run_id in table.run_id:
        folder = out / "runs" / run_id
        for name in ("in.compress", "force.csv", "broken_bonds.csv", "breakage.json", "result.json"):
            assert (folder / name).is_file()
    # The agglomerate's mass [kg] and the mass-specific breakage energy [J/kg].
    from wrapper.microstructure.io import read_agglomerate

    for key, mass in zip(table.agglomerate, table.agglomerate_mass):
        agg = read_agglomerate(out / "agglomerates" / key)
        assert mass == pytest.approx(2500.0 * 4 / 3 * np.pi * np.sum(agg.radii**3), rel=1e-9)
    broken = table.broken.astype(bool)
    np.testing.assert_allclose(table.breakage_energy_per_mass[broken],
                               table.breakage_energy[broken] / table.agglomerate_mass[broken])
    assert table.breakage_energy_per_mass[~broken].isna().all()
    # How the bonds failed: per mode and per region pair (integers), each group summing to
    # the broken bonds, as each run's result.json says; at the peak only where it broke.
    modes = ["n_broken_normal", "n_broken_shear", "n_broken_both"]
    pairs = ["n_broken_core_core", "n_broken_core_shell", "n_broken_shell_shell"]
    assert table.n_broken_bonds.sum() > 0
    assert (table[modes].sum(axis=1) == table.n_broken_bonds).all()
    assert (table[pairs].sum(axis=1) == table.n_broken_bonds).all()
    for row in table.itertuples():
        breakage = json.loads((out / "runs" / row.run_id / "result.json").read_text())["breakage"]
        assert [getattr(row, key) for key in modes + pairs] == [breakage[key] for key in modes + pairs]
    assert table.loc[~broken, [f"{key}_at_peak" for key in modes + pairs]].isna().all().all()
    assert all(str(parquet[key].dtype) == "Int64" for key in modes + pairs)


def test_resume_runs_nothing_again(local_run, tiny_toml):
    out, _ = local_run
    before = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/result.json")}
    counts = run_study(Study.from_toml(tiny_toml), out, workers=2, progress=False)
    assert counts["ran_now"] == {"finished": 0, "failed": 0}
    assert before == {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/result.json")}


def test_dask_local_cluster_equals_local_pool(local_run, tiny_toml):
    distributed = pytest.importorskip("distributed")
    out, _ = local_run
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        dask_out = tiny_toml.parent / "dask"
        counts = run_study(Study.from_toml(tiny_toml), dask_out, scheduler=cluster.scheduler_address,
                           progress=False)
    assert counts["finished"] == 4
    pd.testing.assert_frame_equal(_table(dask_out)[COMPARED], _table(out)[COMPARED])


def test_sigkill_and_resume(local_run, tiny_toml):
    out = tiny_toml.parent / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "wrapper.cli", "study", "run", str(tiny_toml), "--out", str(out),
                             "--workers", "1"], start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    # killed while a run is at work (its stage folder, .ID.xxxxxxxx.tmp, exists) after at
    # least one finished: the runs take well under a second now, so no fixed wait does
    deadline = time.time() + 120
    while time.time() < deadline and not (list((out / "runs").glob("*/result.json"))
                                          and list((out / "runs").glob(".*.tmp"))):
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = len(list((out / "runs").glob("*/result.json")))
    assert 1 <= done_before < 4
    counts = run_study(Study.from_toml(tiny_toml), out, workers=2, progress=False)
    assert counts["finished"] == 4 and counts["missing"] == 0
    assert counts["ran_now"]["finished"] == 4 - done_before
    table = _table(out)
    assert len(table) == 4 and table.run_id.is_unique
    pd.testing.assert_frame_equal(table[COMPARED], _table(local_run[0])[COMPARED])
    assert not [p for p in (out / "runs").iterdir() if p.name.endswith((".tmp", ".old"))]


def test_two_coordinators_on_one_folder(local_run, tiny_toml):
    # Started together (a study restarted while it still runs, two nodes of a cluster):
    # both plan all four runs; each run is simulated by one of them, the other waits for it.
    out = tiny_toml.parent / "together"
    cmd = [sys.executable, "-m", "wrapper.cli", "study", "run", str(tiny_toml), "--out", str(out), "--workers", "2", "--quiet"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [proc.communicate(timeout=300) for proc in procs]
    for proc, (stdout, stderr) in zip(procs, outputs):
        assert proc.returncode == 0 and stderr == "", stderr
        assert "4 finished, 0 failed, 0 missing of 4 runs" in stdout
    ran = [int(re.search(r"\((\d+) run now", stdout)[1]) for stdout, _ in outputs]
    assert sum(ran) == 4, outputs  # every run simulated exactly once
    results = {p.parent.name: json.loads(p.read_text()) for p in (out / "runs").glob("*/result.json")}
    assert len(results) == 4 and all(r["status"] == "ok" and "found" not in r for r in results.values())
    table = _table(out)
    assert len(table) == 4 and set(table.run_id) == set(results)
    for row in table.itertuples():
        breakage = results[row.run_id]["breakage"]
        assert row.steps == results[row.run_id]["steps"] and row.peak_force == breakage["peak_force"]
        assert row.n_broken_bonds == breakage["n_broken_bonds"]
    parquet = pd.read_parquet(out / "results.parquet").sort_values("run_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(parquet[COMPARED], table[COMPARED], check_dtype=False)
    pd.testing.assert_frame_equal(table[COMPARED], _table(local_run[0])[COMPARED])
    leftovers = [p for d in (out, out / "runs", out / "agglomerates") for p in d.iterdir()
                 if p.name.endswith((".tmp", ".old"))]
    assert not leftovers


def test_stage_folders_of_a_task_at_work_are_not_cleaned(tmp_path):
    # A coordinator started while another still runs must not remove that one's stages.
    from wrapper.campaign.store import clean_stale, item_lock, record_result

    runs = tmp_path / "runs"
    busy, stale = runs / ".0123abcd.k2j4h5g6.tmp", runs / ".4567cdef.x1y2z3w4.tmp"
    musen = runs / ".0123abcd.musen.a1b2c3d4.tmp"  # MUSEN's folder beside run 0123abcd
    for folder in (busy, stale, musen):
        folder.mkdir(parents=True)
    with item_lock(runs / "0123abcd"):
        clean_stale(tmp_path)
        assert busy.is_dir() and musen.is_dir() and not stale.exists()
        # Nor is a result recorded for a run that a task works on.
        assert not record_result(runs / "0123abcd", {"status": "failed"}, None)
    clean_stale(tmp_path)
    assert not busy.exists() and not musen.exists()
    assert record_result(runs / "0123abcd", {"status": "failed"}, None)
    assert not record_result(runs / "0123abcd", {"status": "failed", "again": 1}, None)  # not the one seen


def test_leftovers_of_a_task_killed_late_go_with_the_next_task(tmp_path):
    # A killed task whose process still held its lock when the coordinator cleaned up left
    # its stage folder; the next task on that run removes it once it holds the lock.
    from wrapper.campaign.store import clean_stale, item_lock, remove_leftovers

    runs = tmp_path / "runs"
    stage, old = runs / ".89abcdef.q1w2e3r4.tmp", runs / ".89abcdef.t5y6u7i8.old"
    other = runs / ".89abcdee.a1s2d3f4.tmp"
    for folder in (stage, old, other):
        folder.mkdir(parents=True)
    (runs / "89abcdef").mkdir()
    with item_lock(runs / "89abcdef"):
        clean_stale(tmp_path)  # the dying task's lock: nothing of it is removed
        assert stage.is_dir() and old.is_dir() and not other.exists()
    with item_lock(runs / "89abcdef"):
        remove_leftovers(runs / "89abcdef")
    assert not stage.exists() and not old.exists() and (runs / "89abcdef").is_dir()
    assert (runs / ".89abcdef.lock").is_file()


def test_failed_runs_are_recorded_and_others_go_on(tiny_toml):
    # Platens 1 km away make LAMMPS fail ("Too many neighbor bins"; a time step above the
    # stability limit, used here before, is refused before LAMMPS now).
    text = TINY.replace("core_mixing = [0.3, 0.7]", "core_mixing = [0.3]") + "platen_gap = 1e3\n"
    study = Study.from_mapping(__import__("tomllib").loads(text))
    out = tiny_toml.parent / "failing"
    counts = run_study(study, out, workers=2, progress=False)
    assert counts["failed"] == 2 and counts["missing"] == 0
    result = json.loads(next((out / "runs").glob("*/result.json")).read_text())
    assert result["status"] == "failed" and "LAMMPS" in result["error"] and "ERROR" in result["log_tail"]
    table = _table(out)
    assert (table.status == "failed").all() and table.error.str.contains("LAMMPS").all()
    proc = subprocess.run([sys.executable, "-m", "wrapper.cli", "study", "status", str(out)],
                          capture_output=True, text=True)
    assert "failed 2" in proc.stdout and proc.returncode == 0
    # `study run` on it says so: exit 1 (not 0, which a script would take for success) and
    # a line on stderr that points to the list.
    (out.parent / "failing.toml").write_text(text)
    proc = subprocess.run([sys.executable, "-m", "wrapper.cli", "study", "run", str(out.parent / "failing.toml"),
                           "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert proc.returncode == 1 and "2 failed, 0 missing of 2 runs (0 run now)" in proc.stdout
    assert "2 runs failed" in proc.stderr and "study status" in proc.stderr


def test_agglomerate_failure_fails_its_runs_only(tmp_path):
    text = TINY.replace("core_mixing = [0.3, 0.7]", "core_mixing = [0.3]\ndensity = [0.56, 0.66]").replace(
        "max_deformation = 0.06", "max_deformation = 0.02")
    data = __import__("tomllib").loads(text)
    data["packing"] = {"max_iterations": 3000}
    study = Study.from_mapping(data)
    counts = run_study(study, tmp_path / "s", workers=2, progress=False)
    table = _table(tmp_path / "s")
    assert counts["finished"] == 2 and counts["failed"] == 2
    failed = table[table.status == "failed"]
    assert (failed.density == 0.66).all() and failed.error.str.contains("agglomerate not generated").all()


def test_report_of_a_study(local_run):
    out, _ = local_run
    proc = subprocess.run([sys.executable, "-m", "wrapper.cli", "study", "report", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    text = (out / "REPORT.md").read_text()
    assert "Study `tiny`" in text and "4 finished" in text
    assert (out / "report" / "agglomerate_means.csv").exists()


def test_shipped_studies_match_the_paper():
    assert set(shipped_studies()) >= {"table2", "homogeneous", "anisotropy", "radius", "demo"}
    table2 = Study.from_toml("table2")
    assert len(table2.run_plan()) == 11 * 10 * 20
    assert table2.sweep["core_mixing"] == [round(0.1 * k, 1) for k in range(11)]
    homo = Study.from_toml("homogeneous")
    for agg in homo.agglomerate_plan()[::10]:
        p = agg.parameters
        assert p.core_mixing == p.shell_mixing == p.mixing
    assert len(Study.from_toml("anisotropy").run_plan()) == 100
    assert Study.from_toml("radius").sweep["radius"] == [3e-3, 4e-3, 5e-3]


def test_scaling_down_keeps_seeds_and_run_ids(tiny_toml):
    full = Study.from_toml("table2")
    small = full.scaled(agglomerates=2, select={"core_mixing": [0.2, 0.9]})
    by_index = {a.index: a for a in full.agglomerate_plan()}
    for agg in small.agglomerate_plan():
        assert by_index[agg.index].seed == agg.seed and by_index[agg.index].key == agg.key
    assert len(small.run_plan()) == 2 * 2 * 20
    full_ids = {r.run_id for r in full.run_plan()}
    assert {r.run_id for r in small.run_plan()} <= full_ids
    faster = full.scaled(overrides={"compression.speed": 1.0})
    assert {r.run_id for r in faster.run_plan()}.isdisjoint(full_ids)
    seeds = [a.seed for a in full.agglomerate_plan()]
    assert len(set(seeds)) == len(seeds)


def test_set_options_are_validated_together_in_any_order():
    # engine = "musen" is refused with the early stop on, early_stop = false alone is fine:
    # given together, the order of the --set options must not matter.
    radius = Study.from_toml("radius")
    for order in (["compression.engine", "compression.early_stop"], ["compression.early_stop", "compression.engine"]):
        values = {"compression.engine": "musen", "compression.early_stop": False}
        study = radius.scaled(overrides={k: values[k] for k in order})
        assert study.simulation.compression.engine == "musen" and study.simulation.compression.early_stop is False
    with pytest.raises(ParameterError, match="early_stop"):
        radius.scaled(overrides={"compression.engine": "musen"})
    with pytest.raises(ParameterError, match="SECTION.KEY"):
        radius.scaled(overrides={"nosuch.key": 1})


def test_fewer_directions_are_runs_of_the_full_study():
    full = Study.from_toml("table2").scaled(agglomerates=1, select={"core_mixing": [0.3]})
    by_id = {r.run_id: r for r in full.run_plan()}
    previous: set[str] = set()
    for k in (1, 2, 4, 10, 19):
        small = full.scaled(directions=k)
        ids = {r.run_id for r in small.run_plan()}
        assert len(ids) == k and ids <= set(by_id)
        assert previous <= ids  # nested: more directions only add runs
        for r in small.run_plan():  # same index and vector as in the full study
            assert by_id[r.run_id].direction_index == r.direction_index
            assert by_id[r.run_id].direction == r.direction
        previous = ids
    again = Study.from_dict(full.scaled(directions=4).to_dict())
    assert [r.run_id for r in again.run_plan()] == [r.run_id for r in full.scaled(directions=4).run_plan()]
    assert len(full.scaled(directions=20).run_plan()) == 20
    # More than the study has would be a new set sharing none of them: refused.
    with pytest.raises(ParameterError, match="has 20 directions"):
        full.scaled(directions=30)


@pytest.mark.parametrize(
    "data, message",
    [
        ({"study": {"nme": "x"}}, "unknown"),
        ({"agglomerate": {"radius": "4e-3"}}, "must be a number"),
        ({"agglomerate": {"radiuss": 4e-3}}, "unknown"),
        ({"compression": {"speed": -1}}, "speed"),
        ({"study": {"directions": 0}}, ">= 1"),
        ({"study": {"name": "../evil"}}, "name"),
        ({"agglomerate": {"core_mixing": [0.2], "shell_mixing": 0.4}}, "outside"),
    ],
)
def test_bad_study_definitions(data, message):
    with pytest.raises(ParameterError, match=message):
        Study.from_mapping(data)


def test_cli_bad_study(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[study]\nagglomerates = 'many'\n")
    proc = subprocess.run([sys.executable, "-m", "wrapper.cli", "study", "run", str(bad), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert not (tmp_path / "o").exists()
    proc = subprocess.run([sys.executable, "-m", "wrapper.cli", "study", "run", "table2", "--out", str(tmp_path / "o"),
                           "--select", "core_mixing=0.15"], capture_output=True, text=True)
    assert proc.returncode == 2 and "not among" in proc.stderr


def test_reanalyze_rewrites_only_changed_results_and_the_table(local_run, tmp_path, capsys):
    import shutil

    from wrapper.campaign.reanalyze import reanalyze_study
    from wrapper.campaign.store import item_lock
    from wrapper.cli import main

    out = tmp_path / "copy"
    shutil.copytree(local_run[0], out)
    results = sorted((out / "runs").glob("*/result.json"))
    # An older analysis: one run's recorded peak force 10 % off; another run busy.
    stale = json.loads(results[0].read_text())
    right = stale["breakage"]["peak_force"]
    stale["breakage"]["peak_force"] = right * 1.1
    results[0].write_text(json.dumps(stale))
    busy_before = results[1].read_bytes()
    with item_lock(results[1].parent):
        report = reanalyze_study(out, progress=False)
    assert report["finished"] == 3 and report["busy"] == 1 and report["changed"] == 1 and report["unchanged"] == 2
    fixed = json.loads(results[0].read_text())
    assert fixed["breakage"]["peak_force"] == right
    assert fixed["reanalyzed"]["previous_breakage"]["peak_force"] == stale["breakage"]["peak_force"]
    assert json.loads((results[0].parent / "breakage.json").read_text()) == fixed["breakage"]
    assert results[1].read_bytes() == busy_before
    assert report["changes"]["peak_force"]["runs"] == 1
    assert report["changes"]["peak_force"]["max_relative_change"] == pytest.approx(0.1 / 1.1)  # of the old value
    table = pd.read_csv(out / "results.csv").set_index("run_id")
    assert table.loc[fixed["run_id"], "peak_force"] == pytest.approx(right)
    # Again: nothing left to change (the busy run is free now and unchanged).
    assert main(["study", "reanalyze", str(out), "--quiet"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert "4 finished runs re-analysed: 0 changed, 4 unchanged" in line


def test_study_run_help_names_every_shipped_study(capsys):
    from wrapper.cli import main

    with pytest.raises(SystemExit):
        main(["study", "run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in shipped_studies():
        assert name in text
