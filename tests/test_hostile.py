"""A hostile new user: the newer features (impact studies, study reanalyze, gradient models,
the plugin cache, several coordinators) met with odd folders, odd values and bad timing.

Each test is one problem that was found this way and fixed; small studies of tiny
agglomerates (about 150 spheres, runs of a second or two).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from lammps_cases import TINY_STUDY
from wrapper.campaign.runner import run_study
from wrapper.campaign.study import Study
from wrapper.errors import DataError

TINY = TINY_STUDY.format(max_deformation=0.06)
#: One tiny agglomerate thrown at the target at 40 m/s along two directions: two runs.
TINY_IMPACT = """
[study]
name = "tiny_impact"
test = "impact"
seed = 3
agglomerates = 1
directions = 2

[agglomerate]
radius = 0.6e-3
r_large = 0.16e-3
r_small = 0.08e-3
core_mixing = [0.5]

[impact]
velocity = [40.0]
"""


def _cli(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "wrapper.cli", *args], capture_output=True, text=True, **kwargs)


def _one_error_line(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert proc.stderr.startswith("coreshell: error: ") and proc.stderr.count("\n") == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    return proc.stderr


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """A finished tiny compression study (four runs) and a finished tiny impact study (two)."""
    base = tmp_path_factory.mktemp("hostile")
    (base / "tiny.toml").write_text(TINY)
    (base / "impact.toml").write_text(TINY_IMPACT)
    run_study(Study.from_toml(base / "tiny.toml"), base / "tiny", workers=2, progress=False)
    run_study(Study.from_toml(base / "impact.toml"), base / "impact", workers=2, progress=False)
    return base


# ------------------------------------------------------------------ study reanalyze
def test_reanalyze_of_an_impact_study_reanalyses_its_fragments(studies, tmp_path):
    """It used to look for a compression's force.txt in every impact run and give up."""
    from wrapper.campaign.reanalyze import reanalyze_study

    out = tmp_path / "impact"
    shutil.copytree(studies / "impact", out)
    table = pd.read_csv(out / "results.csv")
    report = reanalyze_study(out, progress=False)
    assert (report["finished"], report["unchanged"], report["changed"]) == (2, 2, 0)
    # A result whose recorded impact characteristics are off is put right, and so is the table.
    path = next((out / "runs").glob("*/result.json"))
    result = json.loads(path.read_text())
    true_peak = result["impact"]["peak_force"]
    result["impact"]["peak_force"] = 2 * true_peak
    path.write_text(json.dumps(result))
    report = reanalyze_study(out, progress=False)
    assert (report["changed"], report["unchanged"]) == (1, 1) and report["changes"]["peak_force"]["runs"] == 1
    fixed = json.loads(path.read_text())
    assert fixed["impact"]["peak_force"] == true_peak and fixed["reanalyzed"]["previous_impact"]["peak_force"] == \
        2 * true_peak
    pd.testing.assert_frame_equal(pd.read_csv(out / "results.csv"), table)


def test_reanalyze_goes_past_a_run_with_missing_files_and_rebuilds_the_table(studies, tmp_path):
    """One broken run folder used to stop the re-analysis half-way: runs before it rewritten,
    the table not rebuilt (result.json and results.csv disagreeing), and so on every try."""
    from wrapper.campaign.reanalyze import reanalyze_study

    out = tmp_path / "tiny"
    shutil.copytree(studies / "tiny", out)
    runs = sorted((out / "runs").glob("*/result.json"))
    # The last run in the plan order loses its force file; every other run's result is off.
    plan = [out / r.folder for r in Study.from_toml(studies / "tiny.toml").run_plan()]
    broken = plan[-1]
    for name in ("force.txt", "force.csv"):
        (broken / name).unlink()
    for path in runs:
        if path.parent != broken:
            result = json.loads(path.read_text())
            result["breakage"]["peak_force"] *= 2
            path.write_text(json.dumps(result))
    with pytest.raises(DataError, match=rf"1 of 4 finished runs could not be re-analysed.*{broken.name}.*force.txt"):
        reanalyze_study(out, progress=False)
    table = pd.read_csv(out / "results.csv").set_index("run_id")
    for path in runs:
        if path.parent != broken:
            result = json.loads(path.read_text())
            assert "reanalyzed" in result
            assert table.loc[path.parent.name, "peak_force"] == result["breakage"]["peak_force"]
    proc = _cli("study", "reanalyze", str(out), "--quiet")
    assert broken.name in _one_error_line(proc)


# ------------------------------------------------------------------ input checks before LAMMPS
@pytest.mark.parametrize("sweep, message", [
    (("impact", "velocity = [40.0]", "velocity = [40.0, 1e9]"), "impact velocity 1e\\+09 m/s is above the 1000 m/s"),
    (("tiny", "speed = 2.0", "speed = [2.0, 1000.0]"), "platen speed 1000 m/s is above the 100 m/s"),
])
def test_a_swept_speed_no_deck_can_run_refuses_the_study_before_any_run(tmp_path, sweep, message):
    """A swept impact velocity or platen speed above the limit used to pass the study's
    checks and fail run by run in LAMMPS's renderer, after the agglomerates were made."""
    from wrapper.errors import ParameterError

    name, old, new = sweep
    text = (TINY_IMPACT if name == "impact" else TINY).replace(old, new)
    assert new in text
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(ParameterError, match=message):
        run_study(Study.from_toml(tmp_path / "s.toml"), tmp_path / "out", workers=1, progress=False)
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ the plugin cache
from test_plugin_cache import fake  # noqa: E402,F401  (the fake compiler and a cache of the test's own)


@pytest.mark.parametrize("blocked", ["musen_plugin.so", "musen_plugin.json"])
def test_a_folder_in_the_cache_where_the_library_belongs_is_named_not_the_temporary(fake, blocked):
    """It used to name the build's temporary file (``.build-xxxx.so``), which is gone by then."""
    from wrapper.run.lammps import plugin_build

    folder = plugin_build.cache_dir() / plugin_build.build_key(plugin_build.compiler())
    (folder / blocked).mkdir(parents=True)
    with pytest.raises(plugin_build.PluginBuildError, match="failed: Is a directory") as info:
        plugin_build.plugin_library()
    assert str(info.value).endswith(f"({folder / blocked})") and ".build-" not in str(info.value)
    assert not list(folder.glob(".build-*"))


# ------------------------------------------------------------------ wrong kinds of folder
@pytest.mark.parametrize("command", [
    ["export-musen", "{f}", "--out", "{t}/musen"],
    ["impact", "{f}", "--out", "{t}/run"],
    ["import-musen", "{f}", "--agglomerate", "{f}", "--out", "{t}/run"],
])
def test_a_file_given_as_an_input_folder_is_called_a_file(tmp_path, command):
    """It was "agglomerate folder X does not exist" of a file that exists."""
    f = tmp_path / "a_file"
    f.write_text("not a folder\n")
    proc = _cli(*(a.format(f=f, t=tmp_path) for a in command))
    assert _one_error_line(proc).endswith(f"folder {f} is a file, not a folder\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]
