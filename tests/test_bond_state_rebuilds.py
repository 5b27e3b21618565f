"""The bond state over neighbour-list rebuilds (fix_musen_bond_state.cpp): on one rank the
list copy waits for the new list and each entry takes the state of the entry it matches,
instead of going to the atoms' rows and back; where the atoms were sorted (every 1000 steps
by default) or an entry does not match, it goes through the atoms. Both ways must give the
same compression to the last bit, through broken bonds, sorting and contacts
(CORESHELL_PLUGIN_BOND_STATE_VIA_ATOMS=1 forces the way through the atoms)."""

from __future__ import annotations

import json

from lammps_cases import RAW_FILES, compress_raw

FLAG = "CORESHELL_PLUGIN_BOND_STATE_VIA_ATOMS"


def test_the_state_kept_over_rebuilds_gives_the_run_through_the_atoms(agg_dir, tmp_path):
    kept = compress_raw(agg_dir, tmp_path / "kept", FLAG, on=False)
    through = compress_raw(agg_dir, tmp_path / "atoms", FLAG, on=True)
    broken = [line for line in kept["broken_bonds.txt"].decode().splitlines() if line.strip()]
    assert len(broken) > 10  # entries left the list between rebuilds
    run = json.loads((tmp_path / "kept" / "run.json").read_text())
    assert run["steps_done"] > 2000  # sorted at least twice (atom_modify sort's 1000 steps)
    for name in RAW_FILES:
        assert kept[name] == through[name], name
