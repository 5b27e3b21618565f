"""The top-level Python API and the driver script of docs/python.md (on small agglomerates)."""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import wrapper as cs

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "docs" / "examples" / "breakage_energy.py"


def test_every_public_name_loads_and_is_documented():
    for name in cs.__all__:
        value = getattr(cs, name)
        if callable(value):
            assert value.__doc__, f"wrapper.{name} has no docstring"
    with pytest.raises(AttributeError):
        cs.no_such_name  # noqa: B018


def test_import_wrapper_stays_light():
    # The stages load on first use: importing the package must not import LAMMPS,
    # pandas or the campaign machinery.
    code = "import sys, wrapper; print(sorted(m for m in ('lammps', 'pandas', 'wrapper.campaign.runner') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_docs_page_shows_the_script_as_it_is():
    page = (ROOT / "docs" / "python.md").read_text(encoding="utf-8")
    assert SCRIPT.read_text(encoding="utf-8").strip() in page


def _driver():
    spec = importlib.util.spec_from_file_location("breakage_energy", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_driver_script_end_to_end(tmp_path):
    table = _driver().main(tmp_path, radius=0.6e-3, r_large=0.16e-3, r_small=0.08e-3, core_mixings=(0.3, 0.7),
                           n_directions=2, speed=2.0, max_deformation=0.3)
    assert len(table) == 4 and set(table.core_mixing) == {0.3, 0.7}
    assert (tmp_path / "breakage_energy.png").stat().st_size > 1000
    assert pd.read_csv(tmp_path / "breakage.csv").shape == table.shape
    for row in table.itertuples():
        run = tmp_path / f"run_mC{row.core_mixing:g}_d{row.direction}"
        record = json.loads((run / "run.json").read_text())
        assert record["status"] == "ok" and record["settings"]["binder"]["bond_model"] == "musen/elastic"
        breakage = json.loads((run / "breakage.json").read_text())
        assert breakage["broken"] == row.broken
        if row.broken:  # energy: the integral of a positive force over a positive travel
            assert row.breakage_energy_J > 0 and row.breakage_force_N > 0
            assert 0 < row.deformation_at_breakage <= 0.3 + 0.01
        else:
            assert row.breakage_energy_J is None or math.isnan(row.breakage_energy_J)
    assert table.broken.any(), "no small agglomerate broke by 30 % deformation"
    # Run again: every step is found on disk, nothing is recomputed, same table.
    again = _driver().main(tmp_path, radius=0.6e-3, r_large=0.16e-3, r_small=0.08e-3, core_mixings=(0.3, 0.7),
                           n_directions=2, speed=2.0, max_deformation=0.3)
    pd.testing.assert_frame_equal(again, table)


def test_study_from_python(tmp_path):
    study = cs.Study.from_mapping({
        "study": {"name": "py", "seed": 3, "agglomerates": 1, "directions": 1},
        "agglomerate": {"radius": 0.6e-3, "r_large": 0.16e-3, "r_small": 0.08e-3, "core_mixing": [0.3, 0.7]},
        "compression": {"speed": 2.0, "max_deformation": 0.03},
    })
    counts = cs.run_study(study, tmp_path, workers=2, progress=False)
    assert (counts["finished"], counts["missing"]) == (2, 0)
    table = cs.study_results(tmp_path)
    assert sorted(table.core_mixing) == [0.3, 0.7] and set(table.status) == {"ok"}
    assert cs.load_study(tmp_path) == study
    assert cs.study_counts(study, tmp_path)["finished"] == 2
