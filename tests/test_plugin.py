"""The compiled MUSEN models (wrapper/run/lammps/plugin): build, deck, one run, ranks, errors."""

from __future__ import annotations

import importlib
import os
import json
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

from wrapper.cli import main
from wrapper.run.lammps.deck import render_deck
from wrapper.deck.records import settings_from_record, settings_identity
from wrapper.deck.settings import SimulationSettings
from wrapper.errors import ParameterError
from wrapper.microstructure.io import read_agglomerate
from wrapper.run import compress
from wrapper.run.lammps import plugin_build
from wrapper.run.lammps.loader import lmp_executable

PLUGIN = SimulationSettings()  # the default: the compiled MUSEN models
FAST = PLUGIN.replace("compression", speed=1.0, max_deformation=0.2)


@pytest.fixture(scope="module")
def run_dir(agg_dir):
    out = agg_dir.parent / "run"
    compress(agg_dir, out, FAST, progress=False)
    return out


def test_default_is_the_compiled_models_and_lammps_the_native_profile():
    assert PLUGIN.binder.bond_model == "musen/elastic"
    assert PLUGIN.binder.breakage_rule == "musen" and PLUGIN.binder.damping_ratio == 0.0
    assert PLUGIN.contact.rolling_model == "musen/rolling"
    native = SimulationSettings.from_mapping({"profile": "lammps"})
    assert native.binder.bond_model == "bpm/rotational" and native.binder.breakage_rule == "sum"
    assert native.binder.damping_ratio == 0.1 and native.contact.rolling_model == "sds"
    # The LAMMPS-native profile keeps its runs' ids (no bond_model in them).
    assert "bond_model" not in settings_identity(SimulationSettings.from_mapping({"profile": "lammps"}))["binder"]
    assert settings_identity(PLUGIN)["binder"]["bond_model"] == "musen/elastic"


def test_records_from_before_the_compiled_model_read_as_they_ran():
    old = SimulationSettings.from_mapping({"profile": "lammps"}).to_dict()
    for section, key in (("binder", "bond_model"), ("binder", "breakage_rule"), ("contact", "rolling_model")):
        del old[section][key]
    old["compression"]["profile"] = "default"  # the native model's name then
    settings = settings_from_record(old)
    assert settings.binder.bond_model == "bpm/rotational" and settings.binder.breakage_rule == "sum"
    assert settings.contact.rolling_model == "sds"


@pytest.mark.parametrize("binder, message", [
    ({"bond_model": "musen/elastic", "breakage_rule": "sum", "damping_ratio": 0.0}, "breaks by MUSEN's rule"),
    ({"bond_model": "musen/elastic", "breakage_rule": "musen", "damping_ratio": 0.1}, "no bond damping"),
    ({"bond_model": "elastic"}, "bond_model must be one of"),
])
def test_bad_bond_model_settings(binder, message):
    with pytest.raises(ParameterError, match=message):
        SimulationSettings.from_mapping({"binder": binder})


def test_deck_loads_the_plugin_and_has_musen_coefficients(agg_dir):
    agg = read_agglomerate(agg_dir)
    deck = render_deck(agg, PLUGIN)
    assert deck.plugin
    lines = deck.text.splitlines()
    assert "plugin          load ./musen_plugin.so" in lines
    assert any(line.startswith("bond_style      musen/elastic breakage standard store/local broken") for line in lines)
    coeffs = [line.split()[1:] for line in lines if line.startswith("bond_coeff")]
    assert len(coeffs) == len(agg.bonds)
    values = np.array([[float(v) for v in c[1:]] for c in coeffs])
    binder = PLUGIN.binder
    np.testing.assert_array_equal(values[:, 0], binder.youngs_modulus)
    np.testing.assert_array_equal(values[:, 1], binder.shear_modulus)
    np.testing.assert_array_equal(values[:, 2], 2 * agg.bond_radii)
    np.testing.assert_array_equal(values[:, 3], agg.bond_lengths)
    np.testing.assert_array_equal(values[:, 4:], [[binder.normal_strength, binder.tangential_strength]] * len(agg.bonds))
    # MUSEN's contacts: E* G* e mu_s mu_r of two glass spheres and of glass on a platen
    # (MUSEN's formulas for two materials), the rolling resistance inside the contact law.
    p, w, c = PLUGIN.particles, PLUGIN.wall, PLUGIN.contact
    g_p, g_w = p.youngs_modulus / (2 * (1 + p.poisson_ratio)), w.youngs_modulus / (2 * (1 + w.poisson_ratio))
    pair = next(line for line in lines if line.startswith("pair_coeff"))
    assert pair.split()[:3] == ["pair_coeff", "*", "*"]
    estar, gstar, e, mu, mur = (float(v) for v in pair.split()[3:8])
    assert estar == pytest.approx(p.youngs_modulus / (2 * (1 - p.poisson_ratio**2)), rel=1e-14)
    assert gstar == pytest.approx(g_p / (2 * (2 - p.poisson_ratio)), rel=1e-14)
    assert (e, mu, mur) == (c.restitution, c.friction, c.rolling_friction)
    wall = next(line for line in lines if line.startswith("fix             platens")).split()
    estar_w, gstar_w = float(wall[4]), float(wall[5])
    assert estar_w == pytest.approx(1 / ((1 - p.poisson_ratio**2) / p.youngs_modulus
                                         + (1 - w.poisson_ratio**2) / w.youngs_modulus), rel=1e-14)
    assert gstar_w == pytest.approx(1 / ((2 - p.poisson_ratio) / g_p + (2 - w.poisson_ratio) / g_w), rel=1e-14)
    assert wall[6:9] == [repr(c.restitution), repr(c.friction), repr(c.rolling_friction)]
    assert wall[9:12] == ["plane", "z", "lo"] and wall[13:16] == ["plane", "z", "hi"]
    assert wall[17:] == ["velocity", f"-{PLUGIN.compression.speed!r}"]
    # none of LAMMPS's granular models nor the separate rolling fix is left
    assert not any("hertz/material" in line or line.startswith("fix             rolling") for line in lines)


def test_library_is_cached_and_installed_as_its_own_copy(tmp_path):
    first = plugin_build.plugin_library()
    assert first.is_file() and first.name == plugin_build.PLUGIN_NAME
    assert plugin_build.build_key(plugin_build.compiler()) in str(first)
    cached = first.read_bytes()
    dest = plugin_build.install_plugin(tmp_path)
    assert dest.read_bytes() == cached and os.access(dest, os.X_OK)
    # A file copied over a run folder's library must not rewrite the cache (nor, through
    # it, every other run folder's library and the runs that have it loaded).
    assert not os.path.samefile(dest, first)
    with open(dest, "wb") as out:
        out.write(b"overwritten")
    assert first.read_bytes() == cached


def test_no_compiler_is_one_clear_error(agg_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(plugin_build, "plugin_library", plugin_build.plugin_library.__wrapped__)
    monkeypatch.setenv("CORESHELL_PLUGIN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CXX", "no-such-compiler")
    monkeypatch.setattr(plugin_build.shutil, "which", lambda name: None)
    with pytest.raises(plugin_build.PluginBuildError, match="need a C\\+\\+17 compiler"):
        plugin_build.plugin_library()
    engine_module = importlib.import_module("wrapper.run.lammps.engine")
    monkeypatch.setattr(engine_module, "plugin_library", plugin_build.plugin_library)
    code = main(["compress", str(agg_dir), "--out", str(tmp_path / "run"), "--profile", "default"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "install g++" in err[0]
    assert not (tmp_path / "run").exists()


def test_run_records_bonds_as_lammps_counts_them(run_dir, agg_dir):
    record = json.loads((run_dir / "run.json").read_text())
    assert record["status"] == "ok"
    force = pd.read_csv(run_dir / "force.csv")
    broken = pd.read_csv(run_dir / "broken_bonds.csv")
    agg = read_agglomerate(agg_dir)
    # Every broken bond once, each a bond of the agglomerate (lower id first), and the
    # count LAMMPS reports agrees with the records at every sample.
    pairs = list(zip(broken.i, broken.j))
    assert len(pairs) == len(set(pairs)) and len(pairs) > 0
    assert set(pairs) <= {tuple(b) for b in agg.bonds}
    assert (broken.i < broken.j).all()
    for _, row in force.iloc[::50].iterrows():
        assert row.bonds_intact == len(agg.bonds) - int((broken.time <= row.time + 1e-15).sum())


def test_kept_deck_rerun_by_lmp_is_identical(run_dir, tmp_path):
    for name in ("in.compress", "agglomerate.data", plugin_build.PLUGIN_NAME):
        shutil.copy(run_dir / name, tmp_path / name)
    subprocess.run([lmp_executable(), "-in", "in.compress", "-log", "log.lammps", "-screen", "none"],
                   cwd=tmp_path, check=True)
    assert (tmp_path / "force.txt").read_bytes() == (run_dir / "force.txt").read_bytes()
    assert (tmp_path / "broken_bonds.txt").read_bytes() == (run_dir / "broken_bonds.txt").read_bytes()


@pytest.mark.parametrize("newton", ["off off", "off on"])
def test_the_broken_bond_fix_counts_the_bonds_as_nbond_atom(run_dir, tmp_path, newton):
    # f_broken[1] (the decks' bonds_intact) against LAMMPS's own count, at every step of
    # the kept deck, with the bonds listed on both atoms (newton_bond off) or on one
    for name in ("in.compress", "agglomerate.data", plugin_build.PLUGIN_NAME):
        shutil.copy(run_dir / name, tmp_path / name)
    deck = (tmp_path / "in.compress").read_text()
    assert "newton          off off\n" in deck and "variable        bonds_intact equal f_broken[1]\n" in deck
    deck = deck.replace("newton          off off\n", f"newton          {newton}\n")
    deck = deck.replace("variable        bonds_intact equal f_broken[1]\n",
                        "variable        bonds_intact equal f_broken[1]\ncompute nb all nbond/atom\n"
                        "compute nbs all reduce sum c_nb\n"
                        'fix counts all print 1 "$(step) $(f_broken[1]:%.0f) $(c_nbs/2:%.0f)" file counts.txt '
                        "screen no\n")
    (tmp_path / "in.compress").write_text(deck)
    subprocess.run([lmp_executable(), "-in", "in.compress", "-log", "log.lammps", "-screen", "none"],
                   cwd=tmp_path, check=True)
    counts = np.loadtxt(tmp_path / "counts.txt", comments="#", ndmin=2)
    assert counts[-1, 1] < counts[0, 1] - 10  # bonds broke
    assert np.array_equal(counts[:, 1], counts[:, 2])


def test_two_ranks_give_one_ranks_curve(agg_dir, run_dir, tmp_path):
    record = compress(agg_dir, tmp_path / "two", FAST, ranks=2, progress=False)
    assert record["status"] == "ok" and record["ranks"] == 2
    one = pd.read_csv(run_dir / "force.csv")
    two = pd.read_csv(tmp_path / "two" / "force.csv")
    assert len(one) == len(two)
    peak = one.force_top.max()
    intact = one.bonds_intact == one.bonds_intact.iloc[0]
    # Up to the first broken bond the two differ by round-off only (sums in another order).
    assert np.abs(two.force_top[intact] - one.force_top[intact]).max() <= 2e-3 * peak
    assert two.force_top.max() == pytest.approx(peak, rel=0.05)
    # Each broken bond is recorded once, by one of the ranks.
    broken = pd.read_csv(tmp_path / "two" / "broken_bonds.csv")
    assert len(broken) == len(set(zip(broken.i, broken.j)))
    assert two.bonds_intact.iloc[-1] == two.bonds_intact.iloc[0] - len(broken)


def _lmp_error(tmp_path, bond_coeff: str) -> str:
    from lammps_cases import PLUGIN_HEAD, bpm_data, plugin_folder

    plugin_folder(tmp_path, "two.data", bpm_data([(5e-4, 0.0, 0.0, 0.0), (5e-4, 5e-4, 0.0, 0.0)], [(1, 2)]))
    (tmp_path / "in.test").write_text(PLUGIN_HEAD + f"read_data two.data\nbond_style musen/elastic\n{bond_coeff}\nrun 0\n")
    out = subprocess.run([lmp_executable(), "-in", "in.test", "-log", "none"], cwd=tmp_path,
                         capture_output=True, text=True)
    assert out.returncode != 0
    return out.stdout + out.stderr


@pytest.mark.parametrize("line, message", [
    ("bond_coeff 1 4e8 1.5e8 1e-4 5e-4 5e7", "bond_coeff T E G D L0 sigma tau"),
    ("bond_coeff 1 4e8 1.5e8 -1e-4 5e-4 5e7 5e7", "D must be > 0"),
    ("bond_coeff 1 4e8 1.5e8 1e-4 5e-4 abc 5e7", "Expected floating point"),
])
def test_bad_coefficients_are_lammps_input_errors(tmp_path, line, message):
    assert message in _lmp_error(tmp_path, line)
