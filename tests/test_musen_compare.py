"""Comparing two runs (``wrapper.analysis.compare``) and the bookkeeping of
``research/musen_compare.py`` and ``research/musen_realisations.py``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from wrapper.analysis.compare import RunCurves, compare_runs
from wrapper.errors import ParameterError

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "research"))
import musen_compare  # noqa: E402


# ------------------------------------------------------------------ comparing two runs
def _curves(scale: float = 1.0, shift: float = 0.0, broken_times=(1e-3, 2e-3, 3e-3)) -> RunCurves:
    x = np.linspace(0, 2e-3, 201)
    force = scale * 300 * np.sin(np.pi * x / 2.4e-3)
    peak = int(np.argmax(force))
    breakage = {"broken": True, "peak_force": float(force[peak]), "breakage_force": float(force[peak]),
                "deformation_at_breakage": 0.2 + shift, "breakage_energy": 0.3 * scale,
                "displacement_at_breakage": 1.9e-3, "time_at_breakage": 2.5e-3, "platen": "top"}
    return RunCurves(x, force, np.array(broken_times), breakage)


def test_compare_runs():
    ref = _curves()
    same = compare_runs(ref, ref)
    assert same.rms_to_peak == 0.0 and same.peak_force == 1.0 and same.broken_at_breakage == 1.0
    higher = compare_runs(_curves(1.1, 0.02, (1e-3,)), ref)
    # Up to the reference's peak the curves differ by 10 % of it at the peak, less before.
    assert 0.05 < higher.rms_to_peak < 0.1
    assert higher.peak_force == pytest.approx(1.1) and higher.breakage_energy == pytest.approx(1.1)
    assert higher.deformation_at_breakage == pytest.approx(1.1) and higher.broken_at_breakage == pytest.approx(0.5)
    assert same.energy_at_peak is None  # not in these breakage records


# ------------------------------------------------------------------ the benchmark's bookkeeping
def test_musen_compare_modes_and_summary():
    name, tables = musen_compare.parse_mode("free=default,contact.twisting_model=none")
    assert name == "free" and tables == {"profile": "default", "contact": {"twisting_model": "none"}}
    settings = musen_compare.case_settings({"timestep": 1e-7, "speed": 0.5}, tables)
    assert settings.contact.twisting_model == "none" and settings.compression.max_deformation == 0.35
    assert settings.binder.breakage_rule == "musen" and settings.compression.timestep == 1e-7
    with pytest.raises(ParameterError):
        musen_compare.parse_mode("free=default,twisting_model")

    def row(case, mode, energy, peak, ms):
        comparison = {"rms_to_peak": 0.03, "peak_force": peak / 300, "deformation_at_breakage": 1.0,
                      "breakage_force": peak / 300, "breakage_energy": energy / 0.4, "broken_at_breakage": 1.0,
                      "deformation_at_peak": 1.0, "energy_at_peak": energy / 0.4}
        return {"case": case, "mode": mode, "comparison": comparison, "ms_per_step": ms, "shear_check_share": 0.1,
                "shear_breaks": 3,
                "ours": {"peak_force": peak, "breakage_energy": energy, "deformation_at_breakage": 0.2,
                         "breakage_force": peak, "broken_at_breakage": 900, "energy_at_peak": energy,
                         "deformation_at_peak": 0.1},
                "musen": {"peak_force": 300.0, "breakage_energy": 0.4, "deformation_at_breakage": 0.2,
                          "breakage_force": 300.0, "broken_at_breakage": 900, "energy_at_peak": 0.4,
                          "deformation_at_peak": 0.1}}

    rows = [row("a", "default", 0.2, 200, 2.0), row("b", "default", 0.16, 190, 2.2),
            row("a", "musen", 0.42, 310, 2.3), row("b", "musen", 0.35, 290, 2.5)]
    summary = musen_compare.summarise(rows, ["default", "musen"])
    assert summary["musen"]["breakage_energy_ratio_of_means"] == pytest.approx(0.9625)
    assert summary["musen"]["breakage_energy_worst"] == pytest.approx(0.875)
    assert summary["musen"]["targets"]["mean_breakage_energy_within_5pc"]
    assert not summary["default"]["targets"]["mean_breakage_energy_within_5pc"]
    # RMS 3 %: just within; the case energies 0.875 and 1.05 within 25 %; the peak force 1.0 of MUSEN's
    assert summary["musen"]["targets"]["rms_at_most_3pc_every_case"]
    assert summary["musen"]["targets"]["no_case_breakage_energy_beyond_25pc"]
    assert summary["musen"]["targets"]["mean_peak_force_within_3pc"]
    assert not summary["default"]["targets"]["mean_peak_force_within_3pc"]
    assert summary["musen"]["cost_per_step_vs_default"] == pytest.approx(2.4 / 2.1)
    text = musen_compare.markdown(rows, summary, {"default": "default", "musen": "musen"})
    assert "| a | musen |" in text and "ratio" in text


def test_musen_realisations_means_and_spread(tmp_path):
    # Two realisations of one mode: per characteristic the six-case mean of each, the mean
    # of those and their spread; cases missing from one realisation are left out of all.
    import musen_realisations

    def output(name, mode, ratios):
        rows = [{"case": case, "mode": mode, "comparison": {"energy_at_peak": e, "peak_force": 1.0}}
                for case, e in ratios.items()]
        path = tmp_path / name
        path.write_text(json.dumps({"rows": rows}))
        return f"{path}:{mode}"

    a = output("a.json", "default", {"c1": 1.2, "c2": 1.0, "c3": 0.5})
    b = output("b.json", "default_r2", {"c1": 1.0, "c2": 0.9})
    summary = musen_realisations.summarise([musen_realisations.load(a), musen_realisations.load(b)])
    assert summary["cases"] == ["c1", "c2"]
    energy = summary["means"]["energy_at_peak"]
    assert energy["per_realisation"] == pytest.approx([1.1, 0.95])
    assert energy["mean"] == pytest.approx(1.025) and energy["spread"] == pytest.approx(0.15)
    assert summary["per_case"]["energy_at_peak"]["c1"] == [1.2, 1.0]
    assert summary["means"]["breakage_energy"]["mean"] is None
    with pytest.raises(SystemExit, match="no rows"):
        musen_realisations.load(f"{tmp_path / 'a.json'}:musen")
