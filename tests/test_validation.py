"""The validation cases of docs/validation.md: LAMMPS decks against reference/ and theory."""

from __future__ import annotations

import subprocess
import sys

import pytest

from wrapper.validation.cases import CASES


@pytest.mark.parametrize("name", list(CASES))
def test_case_passes(name):
    rows = CASES[name]()
    assert rows
    failed = [r for r in rows if not r.passed]
    assert not failed, "\n".join(f"{r.quantity}: LAMMPS {r.lammps}, reference {r.reference}, "
                                 f"analytic {r.analytic}, error {r.error:.3g} > {r.tolerance:.3g}" for r in failed)


def test_breakage_rules_differ_under_mixed_loading():
    rows = {r.quantity: r for r in CASES["modes"]() if r.case == "3 tension + twist"}
    lammps = rows["LAMMPS breakage sum at the last intact step (< 1, next step >= 1)"].lammps
    musen = rows["MUSEN's criterion there (MUSEN breaks at 1)"].lammps
    assert lammps == pytest.approx(1.0, abs=0.01)
    assert musen < 0.8  # MUSEN's bond would hold on: LAMMPS's is weaker under mixed loads


def test_reference_imports_nothing_from_wrapper():
    code = "import sys, reference; assert not any(m == 'wrapper' or m.startswith('wrapper.') for m in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_cli_validate_one_case(tmp_path):
    report = tmp_path / "validation.md"
    proc = subprocess.run([sys.executable, "-m", "wrapper.cli", "validate", "--cases", "tension", "--report",
                           str(report)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "passed, 0 failed" in proc.stdout
    assert "| 2 bond tension |" in report.read_text()
    assert (tmp_path / "images" / "validation_1.png").exists()
    proc = subprocess.run([sys.executable, "-m", "wrapper.cli", "validate", "--cases", "nothing"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
