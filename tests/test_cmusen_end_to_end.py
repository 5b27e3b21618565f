"""MUSEN itself against the default LAMMPS model, end to end through the command line.

Runs only where MUSEN's command-line program (``CMUSEN`` or ``cmusen``) is on PATH
(docs/musen.md, "Building CMUSEN on Linux"); elsewhere it is skipped and says why. One
small agglomerate (156 spheres, 678 bonds) is generated, compressed to 15 % by CMUSEN
(``--engine musen``) and by LAMMPS with the compiled MUSEN models (the default), and
both runs are analysed; the two force curves must agree as the six reference cases do
(docs/musen.md: RMS up to the peak 0.7-1.3 % of the peak there; 1.2 % here when written).
About 10 s with CMUSEN.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from wrapper.cli import main

CMUSEN = shutil.which("CMUSEN") or shutil.which("cmusen")

pytestmark = pytest.mark.skipif(CMUSEN is None, reason="CMUSEN not on PATH (docs/musen.md: Building CMUSEN on Linux)")

GENERATE = ["--seed", "5", "--radius", "1.0e-3", "--r-large", "0.25e-3", "--r-small", "0.125e-3",
            "--core-mixing", "0.7"]
COMPRESS = ["--max-deformation", "0.15", "--speed", "1.0", "--quiet"]


def _curve(run) -> pd.DataFrame:
    return pd.read_csv(run / "force.csv")


def test_cmusen_and_lammps_agree_end_to_end(tmp_path, capsys):
    agg = tmp_path / "agg"
    assert main(["generate", "--out", str(agg), *GENERATE]) == 0
    assert main(["compress", str(agg), "--out", str(tmp_path / "musen"), "--engine", "musen", *COMPRESS]) == 0
    assert main(["compress", str(agg), "--out", str(tmp_path / "lammps"), *COMPRESS]) == 0
    for name in ("musen", "lammps"):
        assert main(["analyze", str(tmp_path / name)]) == 0
        for written in ("breakage.json", "fragments.json", "force.png"):
            assert (tmp_path / name / written).is_file()
    capsys.readouterr()

    musen_record = json.loads((tmp_path / "musen" / "run.json").read_text())
    lammps_record = json.loads((tmp_path / "lammps" / "run.json").read_text())
    assert musen_record["engine"] == "musen" and musen_record["status"] == "ok"
    assert lammps_record["settings"]["compression"]["engine"] == "lammps" and lammps_record["status"] == "ok"
    # the same time step (the project's rule, written into MUSEN's job script)
    assert musen_record["deck"]["timestep"] == pytest.approx(lammps_record["deck"]["timestep"], rel=1e-12)

    m, lm = _curve(tmp_path / "musen"), _curve(tmp_path / "lammps")
    assert m["bonds_intact"].iloc[0] == lm["bonds_intact"].iloc[0] == 678
    end = min(m["deformation"].max(), lm["deformation"].max())
    assert end > 0.149
    grid = np.linspace(0.0, end, 400)
    fm = np.interp(grid, m["deformation"], m["force_top"])
    fl = np.interp(grid, lm["deformation"], lm["force_top"])
    peak = int(np.argmax(fm))
    assert fm[peak] > 1.0  # N: the agglomerate was loaded
    rms_to_peak = np.sqrt(np.mean((fm[: peak + 1] - fl[: peak + 1]) ** 2)) / fm[peak]
    assert rms_to_peak < 0.03, rms_to_peak
    assert fl.max() == pytest.approx(fm.max(), rel=0.06)
    # both record broken bonds the same way (MUSEN's from its final bond states)
    broken_m = m["bonds_intact"].iloc[0] - m["bonds_intact"].iloc[-1]
    broken_l = lm["bonds_intact"].iloc[0] - lm["bonds_intact"].iloc[-1]
    assert abs(int(broken_m) - int(broken_l)) <= max(5, 0.3 * max(broken_m, broken_l))
