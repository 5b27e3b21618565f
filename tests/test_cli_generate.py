"""`coreshell generate` and `coreshell plot`: files, reproducibility and bad input."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from wrapper.cli import main
from wrapper.microstructure.io import read_agglomerate

SMALL = ["--radius", "2e-3"]


def run_cli(*args):
    """Run the real console entry point in a subprocess (stdout, stderr, exit code)."""
    proc = subprocess.run(
        [sys.executable, "-m", "wrapper.cli", *args], capture_output=True, text=True
    )
    return proc.stdout, proc.stderr, proc.returncode


def test_generate_writes_the_files(tmp_path):
    out = tmp_path / "agg"
    assert main(["generate", "--out", str(out), "--seed", "4", *SMALL]) == 0
    with (out / "particles.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["id", "x", "y", "z", "radius", "region"]
    assert [int(r["id"]) for r in rows] == list(range(len(rows)))
    assert {r["region"] for r in rows} == {"core", "shell"}
    with (out / "bonds.csv").open() as fh:
        bonds = list(csv.DictReader(fh))
    assert list(bonds[0]) == ["i", "j", "radius", "length"]
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "n_particles", "n_large", "n_bonds", "packing_density", "core_radius",
        "mixing_ratio_core", "mixing_ratio_shell", "binder_fraction", "threshold", "seed",
        "parameters",
    ):
        assert key in summary
    assert summary["n_particles"] == len(rows)
    assert summary["n_bonds"] == len(bonds)
    assert summary["seed"] == 4
    assert summary["parameters"]["radius"] == 2e-3
    # Bond lengths are the centre distances of the named particles.
    x = np.array([[float(r[c]) for c in "xyz"] for r in rows])
    b = bonds[0]
    assert float(b["length"]) == pytest.approx(np.linalg.norm(x[int(b["i"])] - x[int(b["j"])]))


def test_same_seed_same_bytes(tmp_path):
    for name in ("a", "b"):
        assert main(["generate", "--out", str(tmp_path / name), "--seed", "9", *SMALL]) == 0
    for f in ("particles.csv", "bonds.csv", "summary.json", "agglomerate.dump"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
    assert main(["generate", "--out", str(tmp_path / "c"), "--seed", "10", *SMALL]) == 0
    assert (tmp_path / "a" / "particles.csv").read_bytes() != (tmp_path / "c" / "particles.csv").read_bytes()


def test_round_trip_and_dump(tmp_path):
    out = tmp_path / "agg"
    main(["generate", "--out", str(out), "--seed", "2", *SMALL])
    agg = read_agglomerate(out)
    summary = json.loads((out / "summary.json").read_text())
    assert agg.n_particles == summary["n_particles"]
    assert agg.bond_volumes.sum() / summary["binder_volume"] == pytest.approx(1.0, rel=1e-12)
    lines = (out / "agglomerate.dump").read_text().splitlines()
    assert lines[0] == "ITEM: TIMESTEP" and lines[3] == str(agg.n_particles)
    assert lines[8] == "ITEM: ATOMS id type radius x y z region"
    first = lines[9].split()
    assert int(first[0]) == 1 and float(first[2]) == agg.radii[0]
    assert float(first[3]) == agg.positions[0, 0]


def test_config_file_and_override(tmp_path):
    cfg = tmp_path / "agg.toml"
    cfg.write_text('radius = 2e-3\ncore_mixing = 0.3\nseed = 5\n[packing]\ncontraction_rate = 1e-3\n')
    out = tmp_path / "agg"
    assert main(["generate", "--out", str(out), "--config", str(cfg), "--core-mixing", "0.8"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["parameters"]["core_mixing"] == 0.8
    assert s["parameters"]["radius"] == 2e-3
    assert s["seed"] == 5
    assert s["packing"]["contraction_rate"] == 1e-3


def test_fresh_seed_is_recorded(tmp_path):
    out = tmp_path / "agg"
    assert main(["generate", "--out", str(out), *SMALL]) == 0
    seed = json.loads((out / "summary.json").read_text())["seed"]
    assert isinstance(seed, int)
    main(["generate", "--out", str(tmp_path / "again"), "--seed", str(seed), *SMALL])
    assert (out / "particles.csv").read_bytes() == (tmp_path / "again" / "particles.csv").read_bytes()


BAD_INPUTS = [
    (["--core-mixing", "0.2", "--shell-mixing", "0.4"], "outside (0, 1)"),
    (["--r-small", "0.6e-3"], "smaller than r_large"),
    (["--r-small", "-1e-4"], "r_small must be > 0"),
    (["--radius", "-4e-3"], "radius must be > 0"),
    (["--density", "0.9"], "random close packing"),
    (["--core-mixing", "0.5"], "give core_radius"),
    (["--radius", "four"], "invalid float value"),
    (["--seed", "x"], "invalid int value"),
    (["--seed", "-3"], "seed must be >= 0"),
    (["--colour", "red"], "unrecognized arguments"),
]


@pytest.mark.parametrize("args, message", BAD_INPUTS, ids=[m for _, m in BAD_INPUTS])
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, args, message):
    out = tmp_path / "agg"
    stdout, stderr, code = run_cli("generate", "--out", str(out), *args)
    assert code == 2
    assert stderr.count("\n") == 1 and message in stderr, stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "text, message",
    [
        ("radius = 2e-3\nradiuss = 1\n", "unknown config key"),
        ('radius = "2e-3"\n', "must be a number"),
        ("[packing]\ntau = 1\n", "unknown packing setting key"),
        ("radius = [\n", "not valid TOML"),
        ('seed = "abc"\n', "seed must be an integer"),
    ],
)
def test_bad_config(tmp_path, text, message):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    out = tmp_path / "agg"
    _, stderr, code = run_cli("generate", "--out", str(out), "--config", str(cfg))
    assert code == 2 and stderr.count("\n") == 1 and message in stderr, stderr
    assert not out.exists()


def test_missing_config(tmp_path):
    _, stderr, code = run_cli("generate", "--out", str(tmp_path / "a"), "--config", str(tmp_path / "no.toml"))
    assert code == 2 and "does not exist" in stderr


def test_plot_writes_png(tmp_path):
    out = tmp_path / "agg"
    main(["generate", "--out", str(out), "--seed", "1", *SMALL])
    assert main(["plot", str(out)]) == 0
    png = (out / "cut.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


@pytest.mark.parametrize("damage", ["missing", "header", "number", "bond-id"])
def test_plot_of_corrupt_folder(tmp_path, damage):
    out = tmp_path / "agg"
    main(["generate", "--out", str(out), "--seed", "1", *SMALL])
    p, b = out / "particles.csv", out / "bonds.csv"
    if damage == "missing":
        p.unlink()
    elif damage == "header":
        p.write_text("a,b\n" + p.read_text().split("\n", 1)[1])
    elif damage == "number":
        p.write_text(p.read_text().replace("e-", "q-", 1))
    else:
        b.write_text(b.read_text() + "0,999999,1e-4,1e-3\n")
    _, stderr, code = run_cli("plot", str(out))
    assert code == 2 and stderr.count("\n") == 1, stderr
    assert not (out / "cut.png").exists()


def test_plot_of_missing_folder(tmp_path):
    _, stderr, code = run_cli("plot", str(tmp_path / "nothing"))
    assert code == 2 and "does not exist" in stderr
