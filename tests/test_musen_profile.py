"""The ``musen`` profile: settings, MUSEN's breakage rule in the deck and the driver, the
comparison of two runs, and ``research/musen_compare.py``'s bookkeeping."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import reference
from lammps_cases import SMALL
from wrapper import generate_agglomerate
from wrapper.analysis.compare import RunCurves, compare_runs
from wrapper.campaign.study import Study
from wrapper.cli import main
from wrapper.run.lammps.bond_rule import AT_ONCE, COEFF_COLUMNS, NEVER, RULE_CSV, ShearRule, shear_ratio, shear_rule
from wrapper.run.lammps.deck import render_deck
from wrapper.deck.settings import LATER_SETTINGS, SimulationSettings
from wrapper.errors import ParameterError
from wrapper.microstructure.io import write_agglomerate
from wrapper.run.compress import compress
from wrapper.run.outputs import read_force_raw

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "research"))
import musen_compare  # noqa: E402


# ------------------------------------------------------------------ settings and profiles
def test_profile_sets_musen_models_and_explicit_values_win():
    s = SimulationSettings.from_mapping({"profile": "musen"})
    assert s.binder.breakage_rule == "musen" and s.binder.damping_ratio == 0.0
    assert s.compression.profile == "musen" and s.contact.rolling_model == "musen" and s.contact.spin_drag == 0.0
    # The rest stays at the defaults.
    assert s.contact == SimulationSettings().contact.__class__(rolling_model="musen")
    assert s.particles == SimulationSettings().particles and s.wall == SimulationSettings().wall
    s = SimulationSettings.from_mapping({"compression": {"profile": "musen", "speed": 0.2},
                                         "binder": {"damping_ratio": 0.05}})
    assert s.binder.damping_ratio == 0.05 and s.binder.breakage_rule == "musen" and s.compression.speed == 0.2
    # A resolved profile reads back as itself (run folders and study jobs store to_dict()).
    assert SimulationSettings.from_mapping(s.to_dict()) == s


@pytest.mark.parametrize("data, message", [
    ({"profile": "mucen"}, "profile must be one of"),
    ({"profile": "musen", "compression": {"profile": "default"}}, "two profiles"),
    ({"binder": {"breakage_rule": "max"}}, "breakage_rule must be one of"),
    ({"binder": {"breakage_rule": 1}}, "breakage_rule must be one of"),
    ({"compression": {"check_every": 0}}, "check_every must be >= 1"),
    ({"compression": {"engine": "edem"}}, "engine must be one of"),
    ({"contact": {"spin_drag": 1.0}}, "spin_drag must lie in"),
    ({"contact": {"spin_drag": -0.1}}, "spin_drag must lie in"),
    ({"contact": {"rolling_model": "constant"}}, "rolling_model must be one of"),
])
def test_bad_profile_settings(data, message):
    with pytest.raises(ParameterError, match=message):
        SimulationSettings.from_mapping(data)


def test_profile_is_not_changed_after_reading():
    with pytest.raises(ParameterError, match="profile is chosen when settings are read"):
        SimulationSettings().replace("compression", profile="musen")


def test_run_ids_of_existing_studies_are_unchanged():
    # Pinned from the code before the later settings existed (commit 8e88444), when table2
    # ran in the LAMMPS-native model (then the profile "default", now "lammps"): back on
    # it, its runs are the same runs.
    plan = Study.from_toml("table2").scaled(overrides={"compression.profile": "lammps"}).run_plan()
    assert (plan[0].run_id, plan[-1].run_id, len(plan)) == ("b10bd3a1d909ead4", "7899ab9bbe12b312", 2200)
    assert Study.from_toml("table2").run_plan()[0].run_id != plan[0].run_id  # shipped: the compiled model
    identity = SimulationSettings.from_mapping({"profile": "lammps"}).identity()
    for section, keys in LATER_SETTINGS.items():
        assert not set(keys) & set(identity.get(section, {}))
    musen = SimulationSettings.from_mapping({"profile": "musen"}).identity()
    assert musen["binder"]["breakage_rule"] == "musen" and musen["compression"]["profile"] == "musen"
    assert SimulationSettings().identity()["binder"]["bond_model"] == "musen/elastic"


def test_with_profile_moves_only_the_profiles_values():
    musen = SimulationSettings.from_mapping({"compression": {"profile": "musen", "speed": 0.2},
                                             "binder": {"breakage_rule": "musen", "damping_ratio": 0.05}})
    back = musen.with_profile("lammps")
    # damping 0.05 and the speed were set explicitly: they stay; the rolling model was the
    # profile's: it becomes the lammps profile's.
    assert back.compression.profile == "lammps" and back.compression.speed == 0.2
    assert back.binder.damping_ratio == 0.05 and back.contact.rolling_model == "sds"
    assert back.binder.breakage_rule == "sum"  # musen is the profile's value too
    assert back.binder.bond_model == "bpm/rotational"
    native = SimulationSettings.from_mapping({"profile": "lammps"})
    assert SimulationSettings.from_mapping({"profile": "musen"}).with_profile("lammps") == native
    assert native.with_profile("musen") == SimulationSettings.from_mapping({"profile": "musen"})
    assert native.with_profile("default") == SimulationSettings()
    with pytest.raises(ParameterError, match="profile must be one of"):
        SimulationSettings().with_profile("mucen")
    with pytest.raises(ParameterError, match="profile must be one of"):
        Study.from_toml("table2").scaled(overrides={"compression.profile": "mucen"})


def test_study_compression_table_takes_a_profile():
    study = Study.from_mapping({"study": {"name": "p"}, "agglomerate": {"core_mixing": 0.7},
                                "compression": {"profile": "musen"}})
    assert study.simulation.binder.breakage_rule == "musen"
    base = Study.from_mapping({"study": {"name": "p"}, "agglomerate": {"core_mixing": 0.7}})
    assert study.run_plan()[0].run_id != base.run_plan()[0].run_id


# ------------------------------------------------------------------ the deck
@pytest.fixture(scope="module")
def small():
    return generate_agglomerate(SMALL, 5)


def test_musen_deck_leaves_shear_to_the_driver(small):
    default = render_deck(small)
    musen = render_deck(small, SimulationSettings.from_mapping({"profile": "musen"}))
    assert default.shear_rule is None and default.meta["check_every"] == 0
    rule = musen.shear_rule
    assert len(rule) == len(small.bonds) and musen.meta["breakage_rule"] == "musen"
    rows = [line.split()[2:] for line in musen.text.splitlines() if line.startswith("bond_coeff")]
    values = np.array(rows, dtype=float)
    fcs, tct = COEFF_COLUMNS.index("fcs"), COEFF_COLUMNS.index("tct")
    assert np.all(values[:, fcs] == NEVER) and np.all(values[:, tct] == NEVER)
    # The rule keeps the true limits: tau A and tau J / R_B, and the damping is zero.
    area = np.pi * small.bond_radii**2
    assert rule.column("fcs") == pytest.approx(5e7 * area, rel=1e-12)
    assert rule.column("tct") == pytest.approx(5e7 * np.pi * small.bond_radii**3 / 2, rel=1e-12)
    assert np.all(values[:, COEFF_COLUMNS.index("gn"):] == 0.0)
    # The other columns are the deck's own.
    keep = [k for k in range(len(COEFF_COLUMNS)) if k not in (fcs, tct)]
    assert np.array_equal(values[:, keep], rule.coeffs[:, keep])
    # MUSEN's rolling model: LAMMPS's rolling limit 0, the contact load recorded for the driver.
    assert "rolling sds 100000.0" in musen.text and "contactload all stress/atom NULL pair" in musen.text
    assert all(line.split()[line.split().index("sds") + 3] == "0.0"
               for line in musen.text.splitlines() if " sds " in line)
    assert musen.meta["musen_rolling_friction"] == 0.05 and default.meta["musen_rolling_friction"] == 0.0
    assert "contactload" not in default.text
    # The spin drag (an option): gamma = c I / dt of a small sphere, scaled by the inertia ratio.
    assert not any("viscous/sphere" in line for line in default.text.splitlines() + musen.text.splitlines())
    drag = render_deck(small, SimulationSettings.from_mapping({"contact": {"spin_drag": 0.5}}))
    (line,) = [line.split() for line in drag.text.splitlines() if "viscous/sphere" in line]
    inertia = 0.4 * 2500 * 4 / 3 * np.pi * np.array([SMALL.r_large, SMALL.r_small]) ** 5
    assert float(line[4]) == pytest.approx(0.5 * inertia[1] / drag.meta["timestep"], rel=1e-12)
    assert line[5:7] == ["scale", "1"] and float(line[7]) == pytest.approx(32.0)
    command = rule.break_command(0).split()
    assert command[:2] == ["bond_coeff", "1"] and float(command[2 + fcs]) == AT_ONCE == float(command[2 + tct])


def test_rule_file_reads_back(small, tmp_path):
    rule = render_deck(small, SimulationSettings.from_mapping({"profile": "musen"})).shear_rule
    rule.write(tmp_path)
    back = ShearRule.read(tmp_path)
    for name in ("bond_type", "lower", "upper", "r0", "coeffs"):
        assert np.array_equal(getattr(back, name), getattr(rule, name))
    (tmp_path / RULE_CSV).write_text("type,i\n1,2\n")
    with pytest.raises(Exception, match="columns"):
        ShearRule.read(tmp_path)


def test_shear_ratio_is_the_reference_bonds_shear_and_twist():
    """The driver's rebuilt shear force and twisting torque are those of ``bpm/rotational``
    as the independent reference computes them, on random states."""
    rng = np.random.default_rng(3)
    n = 40
    x0 = rng.normal(size=(n, 3)) * 1e-3
    pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.2])
    m = len(pairs)
    coeffs = np.ones((m, len(COEFF_COLUMNS)))
    for name, lo, hi in (("ks", 1e4, 1e5), ("kt", 1e-4, 1e-3), ("fcs", 0.5, 2.0), ("tct", 1e-4, 1e-3)):
        coeffs[:, COEFF_COLUMNS.index(name)] = rng.uniform(lo, hi, m)
    rule = shear_rule(pairs, x0, coeffs)
    x = x0 + rng.normal(size=(n, 3)) * 2e-5
    q = rng.normal(size=(n, 4)) * 0.05
    q[:, 0] += 1
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    zero = np.zeros(m)
    c = reference.BondCoefficients(kr=zero + 1, ks=rule.column("ks"), kt=rule.column("kt"), kb=zero + 1, fcr=zero + 1,
                                   fcs=rule.column("fcs"), tct=rule.column("tct"), tcb=zero + 1, gn=zero, gs=zero,
                                   gr=zero, gt=zero)
    lo, up = pairs.min(axis=1), pairs.max(axis=1)
    d = x0[lo] - x0[up]
    length = np.linalg.norm(d, axis=1)
    res = reference.bond_forces(lo, up, x, np.zeros((n, 3)), np.zeros((n, 3)), q, length, d / length[:, None], c)
    assert shear_ratio(rule, x, q) == pytest.approx(res.shear_ratio, rel=1e-10)
    subset = np.array([3, 0, 7])
    assert shear_ratio(rule, x, q, subset) == pytest.approx(res.shear_ratio[subset], rel=1e-10)
    # At the reference state there is no shear and no twist.
    assert np.all(shear_ratio(rule, x0, np.tile([1.0, 0, 0, 0], (n, 1))) == 0.0)


def test_checks_in_pieces_are_the_same_simulation(small, tmp_path):
    """Running the chunks in pieces of a few steps (for the shear checks) changes nothing
    but round-off while no bond meets the shear criterion (each ``run`` restarts LAMMPS's
    time sum, which moves the platen): the same force curves for pieces of 1 and 7 steps."""
    write_agglomerate(small, tmp_path / "agg")
    curves = []
    for every in (1, 7):
        s = SimulationSettings.from_mapping({"profile": "musen", "contact": {"rolling_model": "sds"},
                                             "compression": {"max_deformation": 0.01, "check_every": every}})
        record = compress(tmp_path / "agg", tmp_path / f"run{every}", s, progress=False)
        assert record["shear_breaks"] == 0 and record["deck"]["check_every"] == every
        curves.append(read_force_raw(tmp_path / f"run{every}"))
        assert (tmp_path / f"run{every}" / RULE_CSV).is_file()
        log = (tmp_path / f"run{every}" / "log.lammps").read_text()
        assert log.count("run ") < 3 * record["deck"]["n_chunks"] + 10  # one logged piece per chunk
    a, b = curves
    assert len(a) > 10 and np.array_equal(a.step, b.step) and np.array_equal(a.bonds_intact, b.bonds_intact)
    assert np.allclose(a.time, b.time, rtol=1e-12, atol=0)
    # Round-off grows through the contacts (here to about 1e-4 of the largest force).
    assert np.allclose(a.force_top, b.force_top, rtol=0, atol=1e-3 * a.force_top.max())


class FakeLammps:
    """What MusenRolling reads from and writes to LAMMPS, for three spheres."""

    def __init__(self):
        self.radius = np.array([0.25e-3, 0.25e-3, 0.5e-3])
        self.rmass = 2500 * 4 / 3 * np.pi * self.radius**3
        self.omega = np.array([[100.0, 0, 0], [0, 3e4, -4e4], [1.0, 1.0, 0]])
        # Pair virial diagonal: sphere 0 carries 2 N of contacts (-tr = sum d F / 2 = r F with
        # d = 2 r), sphere 1 none, sphere 2 0.5 N; sphere 1 touches the top platen with 4 N.
        self.virial = np.array([[-0.25e-3 * 2.0 / 3] * 3, [0.0] * 3, [-0.5e-3 * 0.5 / 3] * 3])
        self.platen = {"top": np.zeros((3, 8)), "bottom": np.zeros((3, 8))}
        self.platen["top"][1, 3] = -4.0

    def gather_atoms(self, name, kind, count):
        return np.ascontiguousarray({"radius": self.radius, "rmass": self.rmass, "omega": self.omega}[name].ravel())

    def gather(self, name, kind, count):
        data = self.virial if name == "f_contactload" else self.platen[name[2:]]
        return np.ascontiguousarray(data.ravel())

    def scatter_atoms(self, name, kind, count, data):
        self.omega = np.ctypeslib.as_array(data).reshape(-1, 3).copy()


def test_musen_rolling_takes_spin_without_reversing_it():
    from wrapper.run.lammps.rolling import MusenRolling

    lmp = FakeLammps()
    before = lmp.omega.copy()
    rolling = MusenRolling(lmp, friction=0.05, every=10, timestep=1e-7)
    assert rolling.contact_load(lmp) == pytest.approx([2.0, 4.0, 0.5])
    inertia = 0.4 * lmp.rmass * lmp.radius**2
    kick = 0.05 * lmp.radius * np.array([2.0, 4.0, 0.5]) * 10 * 1e-7 / inertia  # rad/s taken
    rolling.check(lmp)
    spin = np.linalg.norm(before, axis=1)
    expected = np.maximum(spin - kick, 0.0)
    assert np.linalg.norm(lmp.omega, axis=1) == pytest.approx(expected)
    assert expected[0] == 0.0 and 0 < expected[1] < spin[1]  # stopped, slowed
    # The direction stays: the torque opposes the spin.
    assert np.cross(lmp.omega[1], before[1]) == pytest.approx(np.zeros(3), abs=1e-9)
    assert lmp.omega[1] @ before[1] > 0


# ------------------------------------------------------------------ the command line
def test_cli_profile_and_engine(small, tmp_path, capsys, monkeypatch):
    write_agglomerate(small, tmp_path / "agg")
    with pytest.raises(SystemExit) as exit_info:
        main(["compress", str(tmp_path / "agg"), "--out", str(tmp_path / "r"), "--profile", "mucen"])
    assert exit_info.value.code == 2 and "invalid choice" in capsys.readouterr().err
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    assert main(["compress", str(tmp_path / "agg"), "--out", str(tmp_path / "r"), "--engine", "musen"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "CMUSEN not found on PATH" in err
    assert not (tmp_path / "r").exists()
    # CMUSEN runs its job to the end: an early stop is refused, not ignored.
    assert main(["compress", str(tmp_path / "agg"), "--out", str(tmp_path / "r"), "--engine", "musen",
                 "--early-stop"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "early_stop is not available with engine" in err
    assert not (tmp_path / "r").exists()
    config = tmp_path / "c.toml"
    config.write_text('profile = "musen"\n[compression]\nmax_deformation = 0.002\n')
    assert main(["compress", str(tmp_path / "agg"), "--out", str(tmp_path / "r"), "--config", str(config)]) == 0
    record = json.loads((tmp_path / "r" / "run.json").read_text())
    assert record["settings"]["binder"]["breakage_rule"] == "musen" and record["settings"]["compression"]["profile"] == "musen"
    config.write_text('profile = "musen"\n[binder]\nbreakage_rule = "sum"\n[compression]\nmax_deformation = 0.002\n')
    assert main(["compress", str(tmp_path / "agg"), "--out", str(tmp_path / "r2"), "--config", str(config),
                 "--profile", "lammps"]) == 0
    record = json.loads((tmp_path / "r2" / "run.json").read_text())
    assert record["settings"]["compression"]["profile"] == "lammps"
    assert record["settings"]["binder"]["damping_ratio"] == 0.1 and record["deck"]["check_every"] == 0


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
    name, tables = musen_compare.parse_mode("exact=musen,compression.check_every=1")
    assert name == "exact" and tables == {"profile": "musen", "compression": {"check_every": 1}}
    settings = musen_compare.case_settings({"timestep": 1e-7, "speed": 0.5}, tables)
    assert settings.compression.check_every == 1 and settings.compression.max_deformation == 0.35
    assert settings.binder.breakage_rule == "musen" and settings.compression.timestep == 1e-7
    with pytest.raises(ParameterError):
        musen_compare.parse_mode("exact=musen,check_every")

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
