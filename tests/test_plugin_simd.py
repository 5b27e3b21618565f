"""The plugin's column loops (the bond, the contacts, the kicks) are built twice, for AVX2
and for SSE2, and each must give the bits of the plain scalar loop: on a processor with
AVX2 the SSE2 build (forced by CORESHELL_PLUGIN_SSE2=1) must give the same compression to
the last bit, through contacts, sliding, rolling, breaking bonds and the energy ledger."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

FILES = ("force.txt", "energy.txt", "broken_bonds.txt")


def _compress(agg_dir, out, sse2: bool):
    env = {**os.environ}
    env.pop("CORESHELL_PLUGIN_SSE2", None)
    if sse2:
        env["CORESHELL_PLUGIN_SSE2"] = "1"
    subprocess.run([sys.executable, "-m", "wrapper.cli", "compress", str(agg_dir), "--out", str(out),
                    "--max-deformation", "0.2", "--speed", "1.0", "--quiet"], check=True, env=env,
                   capture_output=True, text=True)
    return {name: (out / name).read_bytes() for name in FILES}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the two builds are x86-64 Linux's")
def test_the_sse2_build_gives_the_avx2_builds_bits(agg_dir, tmp_path):
    avx2 = _compress(agg_dir, tmp_path / "avx2", sse2=False)
    sse2 = _compress(agg_dir, tmp_path / "sse2", sse2=True)
    # the run has contacts and broken bonds, so every kernel and its selects took part
    broken = [line for line in avx2["broken_bonds.txt"].decode().splitlines() if line.strip()]
    assert len(broken) > 10
    run = json.loads((tmp_path / "avx2" / "run.json").read_text())
    assert run["steps_done"] > 1000
    for name in FILES:
        assert sse2[name] == avx2[name], name
