"""The plugin's column loops (the bond, the contacts, the kicks) are built twice, for AVX2
and for SSE2, and each must give the bits of the plain scalar loop: on a processor with
AVX2 the SSE2 build (forced by CORESHELL_PLUGIN_SSE2=1) must give the same compression to
the last bit, through contacts, sliding, rolling, breaking bonds and the energy ledger."""

from __future__ import annotations

import json
import sys

import pytest

from lammps_cases import RAW_FILES, compress_raw


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the two builds are x86-64 Linux's")
def test_the_sse2_build_gives_the_avx2_builds_bits(agg_dir, tmp_path):
    avx2 = compress_raw(agg_dir, tmp_path / "avx2", "CORESHELL_PLUGIN_SSE2", on=False)
    sse2 = compress_raw(agg_dir, tmp_path / "sse2", "CORESHELL_PLUGIN_SSE2", on=True)
    # the run has contacts and broken bonds, so every kernel and its selects took part
    broken = [line for line in avx2["broken_bonds.txt"].decode().splitlines() if line.strip()]
    assert len(broken) > 10
    run = json.loads((tmp_path / "avx2" / "run.json").read_text())
    assert run["steps_done"] > 1000
    for name in RAW_FILES:
        assert sse2[name] == avx2[name], name
