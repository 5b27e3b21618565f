"""The failure-mode section of docs/results.md (research/results_failure.py): the bond
network per region pair of an agglomerate folder, and the rates it normalises by."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from lammps_cases import SMALL
from wrapper import generate_agglomerate
from wrapper.microstructure.io import write_agglomerate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "research"))
import results_failure  # noqa: E402


def test_the_network_table_counts_each_bond_once_per_region_pair(tmp_path):
    agg = generate_agglomerate(SMALL, 1)
    write_agglomerate(agg, tmp_path / "study" / "agglomerates" / "a1")
    table = results_failure.network_table(tmp_path / "study")
    row = table.iloc[0]
    spheres = pd.read_csv(tmp_path / "study" / "agglomerates" / "a1" / "particles.csv")
    bonds = pd.read_csv(tmp_path / "study" / "agglomerates" / "a1" / "bonds.csv")
    region = spheres.region.to_numpy()
    core = (region[bonds.i] == "core").astype(int) + (region[bonds.j] == "core")
    assert row.bonds == len(bonds)
    assert (row.bonds_core_core, row.bonds_core_shell, row.bonds_shell_shell) == (
        (core == 2).sum(), (core == 1).sum(), (core == 0).sum())
    assert row.bonds_large_large + row.bonds_large_small + row.bonds_small_small == len(bonds)


def _runs(broken_core_core: int) -> pd.DataFrame:
    keys = {"n_broken_bonds": 40, "n_broken_normal": 30, "n_broken_shear": 10, "n_broken_both": 0,
            "n_broken_core_core": broken_core_core, "n_broken_core_shell": 10,
            "n_broken_shell_shell": 30 - broken_core_core}
    row = {"status": "ok", "broken": True, "core_mixing": 0.3, "agglomerate": "a1", "breakage_energy": 0.3,
           **keys, **{f"{k}_at_peak": v // 2 for k, v in keys.items()}}
    row.update({f"budget_breakage_{t}_share": 0.1 for t in results_failure.BUDGET})
    return pd.DataFrame([row])


def test_a_region_pair_breaking_as_often_as_the_network_has_rate_one():
    # 400 bonds: 100 core-core, 100 core-shell, 200 shell-shell; 40 broken (10 %)
    network = pd.DataFrame([{"agglomerate": "a1", "bonds": 400, "bonds_core_core": 100, "bonds_core_shell": 100,
                             "bonds_shell_shell": 200}])
    even = results_failure._per_run(_runs(10), network).iloc[0]
    assert np.isclose(even.broken_breakage, 0.1)
    assert np.isclose(even.shear_share_breakage, 0.25)
    # 10 of 100 core-core (10 %), 10 of 100 core-shell, 20 of 200 shell-shell: all at the
    # network's rate
    for pair in results_failure.PAIRS:
        assert np.isclose(even[f"{pair}_breakage"], 1.0)
    core_first = results_failure._per_run(_runs(20), network).iloc[0]
    assert np.isclose(core_first.core_core_breakage, 2.0) and np.isclose(core_first.shell_shell_breakage, 0.5)
