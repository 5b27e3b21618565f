"""Every command meets an output it cannot write: one line on stderr, exit code 2, nothing
half-written (no stage folder or temporary file left behind).

The outputs are paths under a regular file ("a file where a folder belongs") or in /proc:
permission bits do not stop root, these do. Each command fails before any simulation.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lammps_cases import SMALL
from test_musen_io import write_synthetic_outputs
from wrapper import generate_agglomerate
from wrapper.campaign.study import Study
from wrapper.cli import main
from wrapper.fileio import json_text
from wrapper.microstructure.io import write_agglomerate

TINY = {
    "study": {"name": "tiny", "seed": 7, "agglomerates": 1, "directions": 2},
    "agglomerate": {"radius": 0.6e-3, "r_large": 0.16e-3, "r_small": 0.08e-3, "core_mixing": [0.3]},
    "compression": {"speed": 2.0, "max_deformation": 0.06},
}
MUSEN_SETTINGS = ["--speed", "1", "--max-deformation", "0.2"]  # those of write_synthetic_outputs


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """An agglomerate, a MUSEN folder with (synthetic) CMUSEN outputs, a run folder made
    from them and a study folder without runs."""
    root = tmp_path_factory.mktemp("inputs")
    agg = root / "agg"
    write_agglomerate(generate_agglomerate(SMALL, 1), agg)
    musen = root / "musen"
    write_synthetic_outputs(musen, agg)
    run = root / "run"
    assert main(["import-musen", str(musen), "--agglomerate", str(agg), "--out", str(run), *MUSEN_SETTINGS]) == 0
    study = root / "study"
    study.mkdir()
    (study / "study.json").write_text(json_text(Study.from_mapping(TINY).to_dict()))
    (root / "tiny.toml").write_text(
        "[study]\nname = 'tiny'\nseed = 7\nagglomerates = 1\ndirections = 2\n"
        "[agglomerate]\nradius = 0.6e-3\nr_large = 0.16e-3\nr_small = 0.08e-3\ncore_mixing = [0.3]\n"
    )
    return root


def _leftovers(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.name.endswith((".tmp", ".old"))]


# command -> (arguments, given the inputs folder and a regular file; what must not exist after)
COMMANDS = {
    "generate": lambda i, f: (["generate", "--out", f"{f}/agg", "--seed", "1", "--radius", "0.6e-3",
                               "--r-large", "0.16e-3", "--r-small", "0.08e-3"], None),
    "generate-proc": lambda i, f: (["generate", "--out", "/proc/forbidden", "--seed", "1", "--radius", "0.6e-3",
                                    "--r-large", "0.16e-3", "--r-small", "0.08e-3"], None),
    "plot": lambda i, f: (["plot", f"{i}/agg", "--out", f"{f}/cut.png"], None),
    "compress": lambda i, f: (["compress", f"{i}/agg", "--out", f"{f}/run", "--max-deformation", "0.01"], None),
    "analyze": lambda i, f: (["analyze", f"{i}/run"], None),  # breakage.json is a folder there
    "study-run": lambda i, f: (["study", "run", f"{i}/tiny.toml", "--out", f"{f}/study"], None),
    "study-report": lambda i, f: (["study", "report", f"{i}/study"], f"{i}/study/REPORT.md"),  # report/ a file
    "validate-report": lambda i, f: (["validate", "--cases", "collision", "--report", f"{f}/validation.md"], None),
    "export-musen": lambda i, f: (["export-musen", f"{i}/agg", "--out", f"{f}/musen", *MUSEN_SETTINGS], None),
    "import-musen": lambda i, f: (["import-musen", f"{i}/musen", "--agglomerate", f"{i}/agg", "--out", f"{f}/run",
                                   *MUSEN_SETTINGS], None),
}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_unwritable_output_is_one_line_and_exit_2(command, inputs, tmp_path, capsys):
    work = tmp_path / "inputs"
    shutil.copytree(inputs, work)
    block = tmp_path / "a_file"
    block.write_text("in the way\n")
    (work / "run" / "breakage.json").mkdir()
    (work / "study" / "report").write_text("in the way\n")
    args, absent = COMMANDS[command](work, block)
    before = sorted(p.relative_to(work) for p in work.rglob("*"))
    capsys.readouterr()
    assert main(args) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("coreshell: error: ") and captured.err.count("\n") == 1, captured.err
    assert "Traceback" not in captured.err and captured.out == ""
    assert not _leftovers(tmp_path) and not list(Path("/proc").glob(".forbidden*"))
    assert block.read_text() == "in the way\n"
    if absent is not None:
        assert not Path(absent).exists()
    after = sorted(p.relative_to(work) for p in work.rglob("*"))
    assert after == before


def test_console_script_os_error(tmp_path):
    """The real entry point, as the issue saw it: one line and exit code 2, no traceback."""
    proc = subprocess.run([sys.executable, "-m", "wrapper.cli", *COMMANDS["generate-proc"](None, None)[0]],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == "coreshell: error: /proc/forbidden: No such file or directory\n"


def test_messages_name_the_output_not_the_temporary():
    from wrapper.cli import os_error_line

    exc = FileNotFoundError(2, "No such file or directory", "/x/.results.csv.ab_cd123.tmp", None,
                            "/x/results.csv")
    assert os_error_line(exc) == "/x/results.csv: No such file or directory"
    assert os_error_line(OSError(28, "No space left on device")) == "No space left on device"
    assert os_error_line(PermissionError(13, "Permission denied", "/a/.run.k2j4h5g6.tmp")) == "/a/run: Permission denied"
    assert os_error_line(OSError(18, "Invalid cross-device link", "/a/b", None, "/c/d")) == \
        "/a/b -> /c/d: Invalid cross-device link"
