"""Progress without a terminal: one line per finished run, every 30 s for a compression."""

from __future__ import annotations

import io
import re
import subprocess
import sys

import pytest

from lammps_cases import SMALL, TINY_STUDY
from wrapper import generate_agglomerate
from wrapper.deck.settings import SimulationSettings
from wrapper.errors import ParameterError
from wrapper.microstructure.io import write_agglomerate
from wrapper.progress import LineProgress, format_seconds, progress_mode
from wrapper.run import compress
from wrapper.run.lammps import driver


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_mode():
    assert progress_mode(None, Tty()) == "bar"
    assert progress_mode(None, io.StringIO()) == "lines"
    assert progress_mode(True) == "bar"
    assert progress_mode(False) == "off"
    assert progress_mode("lines") == "lines"
    with pytest.raises(ParameterError):
        progress_mode("loud")


def test_format_seconds():
    assert [format_seconds(s) for s in (0, 42.4, 312, 7500)] == ["0s", "42s", "5m12s", "2h05m"]


def test_lines_at_interval_with_time_left():
    clock, out = FakeClock(), io.StringIO()
    lines = LineProgress("compress", 35.0, "% deformation", interval=30.0, bound=True, number="{:.1f}",
                         stream=out, clock=clock)
    clock.now += 10
    assert not lines.update(1.0)  # before the first interval
    clock.now += 20
    assert lines.update(3.5)
    clock.now += 29
    assert not lines.update(6.0)
    clock.now += 1
    assert lines.update(7.0)
    written = out.getvalue().splitlines()
    # 3.5 % after 30 s: 31.5 % to go at 30 s per 3.5 % -> 270 s
    assert written[0] == "compress: 3.5/35.0 % deformation, elapsed 30s, at most 4m30s left"
    assert written[1].startswith("compress: 7.0/35.0 % deformation, elapsed 1m00s, at most 4m00s left")


def test_line_per_update_counts_and_extra():
    clock, out = FakeClock(), io.StringIO()
    lines = LineProgress("study", 4, "runs", number="{:d}", stream=out, clock=clock)
    for k in range(1, 5):
        clock.now += 60
        assert lines.update(k, "0 failed")
    written = out.getvalue().splitlines()
    assert written[0] == "study: 1/4 runs (0 failed), elapsed 1m00s, about 3m00s left"
    assert written[-1] == "study: 4/4 runs (0 failed), elapsed 4m00s"  # nothing left: no estimate


def test_compression_lines_without_terminal(tmp_path, capfd, monkeypatch):
    write_agglomerate(generate_agglomerate(SMALL, 1), tmp_path / "agg")
    monkeypatch.setattr(driver, "PROGRESS_INTERVAL", 0.0)
    settings = SimulationSettings().replace("compression", speed=1.0, max_deformation=0.02)
    compress(tmp_path / "agg", tmp_path / "run", settings, progress="lines")
    lines = [ln for ln in capfd.readouterr().err.splitlines() if ln.startswith("compress:")]
    assert lines, "no progress lines"
    done = [float(re.match(r"compress: ([\d.]+)/2\.0 % deformation, elapsed", ln).group(1)) for ln in lines]
    assert done == sorted(done) and done[-1] == pytest.approx(2.0, abs=0.05)
    capfd.readouterr()
    compress(tmp_path / "agg", tmp_path / "quiet", settings, progress=False)
    assert "compress:" not in capfd.readouterr().err


TINY = TINY_STUDY.format(max_deformation=0.04)


def test_study_lines_without_terminal_and_quiet(tmp_path):
    toml = tmp_path / "tiny.toml"
    toml.write_text(TINY)
    cli = [sys.executable, "-m", "wrapper.cli", "study", "run", str(toml), "--workers", "2"]
    proc = subprocess.run([*cli, "--out", str(tmp_path / "s")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    runs = [ln for ln in proc.stderr.splitlines() if ln.startswith("study:") and "runs" in ln]
    assert [int(re.match(r"study: (\d)/4 runs \(0 failed\), elapsed \d", ln).group(1)) for ln in runs] == [1, 2, 3, 4]
    assert "study: 2/2 agglomerates generated" in proc.stderr
    proc = subprocess.run([*cli, "--out", str(tmp_path / "q"), "--quiet", "--select", "core_mixing=0.3",
                           "--directions", "1"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "study:" not in proc.stderr and "1 finished" in proc.stdout
