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
from wrapper.errors import DataError, ParameterError

TINY = TINY_STUDY.format(max_deformation=0.06)
#: One tiny agglomerate thrown at the target at 40 m/s along two directions: two runs.
TINY_IMPACT = (TINY_STUDY.format(max_deformation=0.06).replace('name = "tiny"', 'name = "tiny_impact"\ntest = "impact"')
               .replace("seed = 7", "seed = 3").replace("core_mixing = [0.3, 0.7]", "core_mixing = [0.5]")
               .split("[compression]")[0] + "[impact]\nvelocity = [40.0]\n")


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


def test_a_corrupt_study_json_is_one_line_for_every_study_command(tmp_path, capsys):
    from wrapper.cli import main

    for text in ("{", "[]", '{"name": 5}'):
        folder = tmp_path / f"s{len(text)}"
        folder.mkdir()
        (folder / "study.json").write_text(text)
        for command in (["study", "status"], ["study", "report"], ["study", "reanalyze", "--quiet"]):
            argv = [*command[:2], str(folder), *command[2:]]
            assert main(argv) == 2, (text, command)
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and "study.json is unreadable" in err


def test_set_and_select_mean_what_they_say():
    import tomllib

    impact = Study.from_mapping(tomllib.loads(TINY_IMPACT.replace("velocity = [40.0]", "velocity = [20.0, 40.0]")))
    with pytest.raises(ParameterError, match="sweeps it"):  # it was ignored: 20 and 40 m/s ran
        impact.scaled(overrides={"impact.velocity": 30.0})
    assert impact.scaled(select={"impact.velocity": [40.0]}).size() == 2
    compression = Study.from_mapping(tomllib.loads(TINY))
    with pytest.raises(ParameterError, match="belong to impact studies"):  # accepted and did nothing
        compression.scaled(overrides={"impact.velocity": 1e9})
    # A value listed twice was one run id twice, and a row twice in the table.
    with pytest.raises(ParameterError, match="lists a value twice"):
        Study.from_mapping(tomllib.loads(TINY_IMPACT.replace("velocity = [40.0]", "velocity = [20, 20.0]")))
    # A table-valued sweep is selected by its index (the table's column), as --select gradient=0.
    gradient = Study.from_toml("gradient")
    path = next(k for k in gradient.sweep if gradient.sweep_indexed(k))
    assert gradient.scaled(select={path: [0]}).size() == gradient.size() // len(gradient.sweep[path])
    with pytest.raises(ParameterError, match="by index 0.."):
        gradient.scaled(select={path: [len(gradient.sweep[path])]})


def test_select_takes_numbers_toml_does_not():
    from wrapper.cli import _parse_value

    assert _parse_value(".5") == 0.5 and _parse_value("5.") == 5.0 and _parse_value("0.5") == 0.5
    assert _parse_value("lammps") == "lammps" and _parse_value("1e-3.x") == "1e-3.x"
    table2 = Study.from_toml("table2")
    assert table2.scaled(select={"core_mixing": [_parse_value(".5")]}).selected == {"core_mixing": [5]}


def test_a_plugin_cache_that_cannot_hold_the_library_refuses_the_study_up_front(tmp_path, monkeypatch, capsys):
    from wrapper.cli import main
    from wrapper.run.lammps import plugin_build

    (tmp_path / "toml").write_text(TINY)
    blocker = tmp_path / "cache"
    blocker.write_text("a file where the cache folder belongs")
    monkeypatch.setenv("CORESHELL_PLUGIN_CACHE", str(blocker))
    plugin_build.plugin_library.cache_clear()
    try:
        assert main(["study", "run", str(tmp_path / "toml"), "--out", str(tmp_path / "s"), "--quiet"]) == 2
    finally:
        plugin_build.plugin_library.cache_clear()
    assert capsys.readouterr().err.count("\n") == 1
    assert not (tmp_path / "s").exists()  # before anything: not every run failing alike


def test_the_report_says_what_is_swept(studies, tmp_path):
    # It said "Swept: " and nothing more where only one value of everything was given.
    from wrapper.cli import main

    out = tmp_path / "impact"
    shutil.copytree(studies / "impact", out)
    assert main(["study", "report", str(out)]) == 0
    assert "\nSwept: nothing\n" in (out / "REPORT.md").read_text()
