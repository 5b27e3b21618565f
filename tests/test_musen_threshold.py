"""research/musen_threshold.py: the paper's threshold moved, on MUSEN's own runs (issue 14).
Needs the MUSEN reference cases beside the checkout (skips without them, as test_musen_io)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from test_musen_io import REFERENCE

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "research"))
import musen_threshold  # noqa: E402

CASES = sorted(p for p in REFERENCE.glob("mC*") if (p / "run" / "force.csv").is_file()) if REFERENCE.is_dir() else []


@pytest.mark.skipif(not CASES, reason=f"MUSEN reference cases not found at {REFERENCE}")
def test_a_run_against_itself_and_the_papers_threshold():
    case = CASES[0]
    row = musen_threshold.compare_case(case, case / "run")  # MUSEN's run as "ours": every ratio 1
    assert all(r is None or r == pytest.approx(1.0) for r in row["energy_ratio"].values())
    assert row["broken_share_rms"] == 0.0
    # at the paper's threshold the energy is the one the case's own analysis gives
    import json

    expected = json.loads((case / "run" / "breakage.json").read_text())["breakage_energy"]
    assert row["energy_musen"]["0.90"] == pytest.approx(expected, rel=1e-9)
    # a lower threshold is met later or never: the energy cannot fall
    energies = [row["energy_musen"][f"{t:.2f}"] for t in musen_threshold.THRESHOLDS]
    met = [e for e in energies if e is not None]
    assert met == sorted(met) and energies[: len(met)] == met
