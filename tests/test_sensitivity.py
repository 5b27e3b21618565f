"""Sensitivity studies: Morris's elementary effects over what the paper leaves open.

The estimators are SALib's; what is ours is the design's mapping to settings, the
trajectory bookkeeping (complete ones only) and the outputs of a point, so those are what
is tested: against SALib's own test functions with a known ordering, and end to end on a
tiny real study.
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pandas as pd
import pytest

from lammps_cases import TINY_STUDY
from wrapper.campaign.runner import run_study
from wrapper.campaign.sensitivity import Factor, SensitivitySpec, design_points, morris_estimates, point_outputs
from wrapper.campaign.study import Study
from wrapper.errors import ParameterError


def _spec(n: int, trajectories: int = 40, levels: int = 4) -> SensitivitySpec:
    factors = {f"x{k}": [0.0, 1.0] for k in range(n)}
    return SensitivitySpec.from_mapping({"trajectories": trajectories, "levels": levels, "factors": factors}, 1)


def test_morris_on_sobols_g_function_ranks_the_factors_by_their_a():
    # Sobol's g-function: the smaller a_i, the more important x_i (Saltelli et al. 2008).
    from SALib.test_functions import Sobol_G

    a = np.array([0.0, 1.0, 4.5, 9.0, 99.0, 99.0])
    spec = _spec(len(a))
    X = spec.design()
    assert X.shape == (40 * 7, 6) and X.min() >= 0.0 and X.max() <= 1.0
    values = np.array([[spec.factors[j].value(x) for j, x in enumerate(row)] for row in X])
    Y = Sobol_G.evaluate(values, a)
    est = morris_estimates(spec, X, Y)
    mu_star = est["mu_star"]
    assert est["trajectories"] == 40
    assert mu_star[0] > mu_star[1] > mu_star[2] > mu_star[3] > max(mu_star[4], mu_star[5])
    assert mu_star[4] < 0.05 * mu_star[0] and mu_star[5] < 0.05 * mu_star[0]


def test_incomplete_trajectories_are_left_out_and_a_linear_model_gives_its_slopes():
    # y = 3 x0 - 2 x1 + 0 x2 over [0, 1]: every elementary effect over the whole range is
    # the coefficient itself (mu* = |c|, sigma = 0), also when trajectories are missing.
    spec = _spec(3, trajectories=10)
    X = spec.design()
    Y = 3.0 * X[:, 0] - 2.0 * X[:, 1]
    Y[5] = np.nan  # trajectory 1 (rows 4-7) not run yet
    Y[30] = np.nan  # trajectory 7
    est = morris_estimates(spec, X, Y)
    assert est["trajectories"] == 8
    np.testing.assert_allclose(est["mu_star"], [3.0, 2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(est["mu"], [3.0, -2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(est["sigma"], 0.0, atol=1e-12)
    Y[:] = np.nan
    Y[:4] = 1.0
    assert morris_estimates(spec, X, Y) is None  # one complete trajectory: no estimate


def test_factor_kinds_map_levels_to_values():
    f = Factor.from_spec("contact.friction", [0.2, 0.6])
    assert (f.kind, f.value(0.0), f.value(1.0), f.value(0.5)) == ("range", 0.2, 0.6, pytest.approx(0.4))
    g = Factor.from_spec("binder.strength", {"scale": [0.5, 2.0], "log": True,
                                             "settings": ["binder.normal_strength", "binder.tangential_strength"]})
    assert g.value(0.5) == pytest.approx(1.0) and g.value(1.0) == pytest.approx(2.0)
    assert g.assignments(1.0, {"binder.normal_strength": 5e7, "binder.tangential_strength": 4e7}) == {
        "binder.normal_strength": pytest.approx(1e8), "binder.tangential_strength": pytest.approx(8e7)}
    c = Factor.from_spec("network.binder_volume", ["exact", "free_length", "gap"])
    # p = 4 grid levels 0, 1/3, 2/3, 1 over three categories
    assert [c.value(x) for x in (0.0, 1 / 3, 2 / 3, 1.0)] == ["exact", "free_length", "gap", "gap"]
    levels = Factor.from_spec("contact.rolling_friction", [0.01, 0.05, 0.2])
    assert levels.kind == "levels" and levels.value(1.0) == 0.2


TINY = TINY_STUDY.format(max_deformation=0.06)
SCREEN = TINY + """
[sensitivity]
trajectories = 2
levels = 4
seed = 3

[sensitivity.factors]
"contact.twisting_model" = ["marshall", "none"]
"contact.friction" = [0.2, 0.7]
"binder.strength" = { scale = [0.5, 2.0], settings = ["binder.normal_strength", "binder.tangential_strength"] }
"""


def test_a_tiny_sensitivity_study_end_to_end(tmp_path):
    from wrapper.cli import main

    path = tmp_path / "screen.toml"
    path.write_text(SCREEN)
    study = Study.from_toml(path)
    points = design_points(study)
    assert len(points) == 2 * 4 and study.size() == 8 * 4
    # The design depends neither on the order of the factors in the file nor on the
    # round trip through study.json.
    reordered = tomllib.loads(SCREEN)
    reordered["sensitivity"]["factors"] = dict(reversed(list(reordered["sensitivity"]["factors"].items())))
    again = Study.from_mapping(reordered)
    assert [r.run_id for r in again.run_plan()] == [r.run_id for r in study.run_plan()]
    assert [r.run_id for r in Study.from_dict(json.loads(json.dumps(study.to_dict()))).run_plan()] == \
        [r.run_id for r in study.run_plan()]
    # Each point's runs carry its settings (binder strength scaled from the study's 5e7 Pa).
    for x, values, point in points:
        assert point.simulation.contact.friction == values["contact.friction"]
        assert point.simulation.binder.normal_strength == pytest.approx(5e7 * values["binder.strength"])
    out = tmp_path / "s"
    counts = run_study(study, out, workers=2, progress=False)
    assert counts["finished"] == counts["planned"] == len(study.run_plan())
    assert main(["study", "report", str(out)]) == 0
    table = pd.read_csv(out / "sensitivity.csv")
    assert list(table.columns) == ["output", "factor", "mu_star", "mu_star_conf", "sigma", "mu", "trajectories"]
    peak = table[table.output == "peak_force"].set_index("factor")
    assert set(peak.index) == {"binder.strength", "contact.friction", "contact.twisting_model"}
    assert (peak.trajectories == 2).all() and (peak.mu_star >= 0).all()
    # Friction moves the peak force of a loaded packing; it is the largest effect here.
    assert peak.mu_star["contact.friction"] > 0 and peak.mu_star.idxmax() == "contact.friction"
    # mu* recomputed by hand from the points: the mean |difference| along each step.
    pts = pd.read_csv(out / "sensitivity_points.csv")
    f = "contact.friction"
    effects = []
    for _, traj in pts.groupby("trajectory"):
        x, y = traj[f"x_{f}"].to_numpy(), traj["peak_force"].to_numpy()
        step = np.flatnonzero(np.diff(x) != 0)[0]
        effects.append(abs((y[step + 1] - y[step]) / (x[step + 1] - x[step])))
    assert peak.mu_star[f] == pytest.approx(np.mean(effects))
    report = (out / "REPORT.md").read_text()
    assert "Sensitivity screen" in report and "report/morris_peak_force.png" in report
    assert (out / "report" / "morris_peak_force.png").is_file()


def test_point_outputs_follow_the_papers_definitions():
    rows = pd.DataFrame({
        "agglomerate": ["a", "a", "a", "b", "b", "b"], "core_mixing": [0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
        "broken": [True, True, False, True, True, True],
        "breakage_energy": [1.0, 3.0, np.nan, 4.0, 4.0, 7.0], "breakage_force": [1, 1, np.nan, 2, 2, 2],
        "deformation_at_breakage": [0.1, 0.3, np.nan, 0.2, 0.2, 0.2], "peak_force": [1, 2, 3, 4, 5, 6]})
    out = point_outputs(rows, core_mixing=True)
    assert out["broken_share"] == pytest.approx(5 / 6)
    assert out["breakage_energy"] == pytest.approx(19 / 5) and out["peak_force"] == pytest.approx(3.5)
    rel = [0.5, 1.5, 0.8, 0.8, 1.4]  # energy / its agglomerate's mean (2 and 5)
    assert out["relative_energy_variance"] == pytest.approx(np.var(rel, ddof=1))
    assert out["energy_slope_core_mixing"] == pytest.approx(3.0)  # means 2 -> 5 over m_C 0 -> 1
    assert out["relative_energy_slope_core_mixing"] == pytest.approx(3.0 / 3.5)
    assert math.isnan(point_outputs(rows, core_mixing=False)["energy_slope_core_mixing"])


@pytest.mark.parametrize(
    "factors, message",
    [
        ({"contact.frictio": [0.2, 0.7]}, "no setting 'frictio'"),
        ({"nosuch.key": [0.2, 0.7]}, "not a setting"),
        ({"contact.friction": [0.7, 0.2]}, "is empty"),
        ({"contact.friction": [0.5, 0.5]}, "is empty"),
        ({"contact.twisting_model": ["marshall"]}, "at least two values"),
        ({"contact.twisting_model": ["marshall", "spiral"]}, "twisting_model"),
        ({"contact.friction": [0.2, "high"]}, "all numbers or all strings"),
        ({"contact.friction": [-1.0, 0.5]}, "friction"),
        ({"agglomerate.core_mixing": [0.1, 0.9]}, "sweeps core_mixing"),
        ({"a": {"scale": [0.5, 2], "settings": ["contact.friction"]}, "contact.friction": [0.2, 0.3]},
         "set by both"),
        ({}, "at least one factor"),
    ],
)
def test_bad_sensitivity_tables_are_refused(factors, message):
    data = tomllib.loads(TINY)
    data["sensitivity"] = {"trajectories": 2, "factors": factors}
    with pytest.raises(ParameterError, match=message):
        Study.from_mapping(data)


def test_bad_design_settings_and_too_many_points_are_refused(tmp_path, capsys):
    from wrapper.cli import main

    data = tomllib.loads(TINY)
    for table, message in (({"method": "sobol", "factors": {"contact.friction": [0.2, 0.7]}}, "method"),
                           ({"levels": 3, "factors": {"contact.friction": [0.2, 0.7]}}, "even"),
                           ({"trajectories": 1, "factors": {"contact.friction": [0.2, 0.7]}}, ">= 2"),
                           ({"factorz": {}}, "unknown")):
        with pytest.raises(ParameterError, match=message):
            Study.from_mapping({**data, "sensitivity": table})
    path = tmp_path / "big.toml"
    path.write_text(TINY + '[sensitivity]\ntrajectories = 1000\n[sensitivity.factors]\n"contact.friction" = [0.2, 0.7]\n')
    assert main(["study", "run", str(path), "--out", str(tmp_path / "o"), "--max-runs", "1000", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "plans 8,000 runs, more than the limit of 1,000" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()
    # A --set of a factor's setting is refused (the factor sets it).
    with pytest.raises(ParameterError, match="sensitivity factor"):
        Study.from_toml(path).scaled(overrides={"contact.friction": 0.3})


def test_the_shipped_screen_plans_what_its_docs_say():
    study = Study.from_toml("open_choices")
    spec = study.sensitivity_spec
    assert len(spec.factors) >= 10
    assert study.sweep["core_mixing"] == [0.0, 1.0] and study.sweep["radius"] == [3e-3]
    assert study.size() == spec.n_points * 2 * study.agglomerates * study.directions
    names = {f.name for f in spec.factors}
    assert {"contact.restitution", "contact.friction", "contact.rolling_friction", "contact.twisting_model",
            "binder.poisson_ratio", "binder.youngs_modulus", "binder.strength", "compression.speed",
            "network.binder_volume", "network.bond_radius"} <= names


def test_fewer_trajectories_are_the_first_of_the_full_design(tmp_path):
    full = Study.from_toml("open_choices")
    small = full.scaled(trajectories=2, agglomerates=1)
    k = len(full.sensitivity_spec.factors) + 1
    np.testing.assert_array_equal(small.sensitivity_spec.design(), full.sensitivity_spec.design()[:2 * k])
    assert {r.run_id for r in small.run_plan()} <= {r.run_id for r in full.run_plan()}
    assert small.size() == 2 * k * 2 * full.directions
    with pytest.raises(ParameterError, match="has 6"):
        full.scaled(trajectories=7)
    with pytest.raises(ParameterError, match="no \\[sensitivity\\]"):
        Study.from_toml("table2").scaled(trajectories=2)
    from wrapper.campaign.runner import study_differences

    assert study_differences(full, small) == []
