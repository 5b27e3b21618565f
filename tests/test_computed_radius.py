"""An outer radius computed from the overall mixing (issue 17): formula (1) of the paper
generalised to any size distributions, densities and number of regions."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from wrapper.campaign.study import Study
from wrapper.cli import main
from wrapper.errors import ParameterError
from wrapper.microstructure import AgglomerateParameters, generate_agglomerate
from wrapper.microstructure.distributions import DiscreteSizes, LognormalSizes, UniformSizes
from wrapper.microstructure.io import read_agglomerate, write_agglomerate
from wrapper.microstructure.model import MicrostructureModel

LOGNORMAL = {"kind": "lognormal", "median": 0.25e-3, "sigma": 0.3, "r_min": 0.1e-3, "r_max": 0.6e-3}


def two_sizes(m: float) -> dict:
    return {"kind": "discrete", "radii": [0.5e-3, 0.25e-3], "volume_fractions": [m, 1.0 - m]}


def paper_mapping(p: AgglomerateParameters) -> dict:
    return {"radius": p.radius, "mixing": {"radius_at_least": p.r_large, "volume_fraction": p.mixing},
            "regions": [{"density": p.density, "sizes": two_sizes(p.core_mixing)},
                        {"density": p.density, "sizes": two_sizes(p.shell_mixing)}]}


@pytest.mark.parametrize("core_mixing", [0.0, 0.1, 0.3, 0.7, 0.9, 1.0])
def test_paper_parameters_give_formula_one(core_mixing):
    p = AgglomerateParameters(core_mixing=core_mixing)
    model = MicrostructureModel.from_mapping(paper_mapping(p))
    assert model.regions[0].outer_radius == pytest.approx(p.resolved_core_radius(), rel=4e-16)
    assert model.volume_fraction_at_least(p.r_large) == pytest.approx(p.mixing, abs=1e-12)


def test_unequal_densities_follow_the_closed_form():
    # x = r_C^3 / r^3 = eta_S (phi_S - m) / (eta_C (m - phi_C) - eta_S (m - phi_S))
    eta_c, eta_s, phi_c, m = 0.60, 0.50, 0.9, 0.75
    data = {"radius": 4e-3, "mixing": {"radius_at_least": 0.3e-3, "volume_fraction": m},
            "regions": [{"density": eta_c, "sizes": two_sizes(phi_c)}, {"density": eta_s, "sizes": LOGNORMAL}]}
    model = MicrostructureModel.from_mapping(data)
    phi_s = LognormalSizes(**{k: v for k, v in LOGNORMAL.items() if k != "kind"}).volume_fraction_at_least(0.3e-3)
    x = eta_s * (phi_s - m) / (eta_c * (m - phi_c) - eta_s * (m - phi_s))
    assert model.regions[0].outer_radius == pytest.approx(4e-3 * x ** (1 / 3), rel=1e-12)
    assert model.volume_fraction_at_least(0.3e-3) == pytest.approx(m, abs=1e-12)
    assert model.to_dict()["mixing"] == {"radius_at_least": 0.3e-3, "volume_fraction": m}


def test_a_middle_shell_is_solved_between_its_neighbours():
    data = {"radius": 3e-3, "mixing": {"radius_at_least": 0.4e-3, "volume_fraction": 0.4},
            "regions": [{"outer_radius": 1.2e-3, "density": 0.55, "sizes": two_sizes(1.0)},
                        {"density": 0.52, "sizes": two_sizes(0.5)},
                        {"outer_radius": 2.8e-3, "density": 0.5, "sizes": {"kind": "uniform", "r_min": 0.1e-3,
                                                                           "r_max": 0.3e-3}},
                        {"density": 0.5, "sizes": two_sizes(0.2)}]}
    model = MicrostructureModel.from_mapping(data)
    outer = [r.outer_radius for r in model.regions]
    assert 1.2e-3 < outer[1] < 2.8e-3
    assert model.volume_fraction_at_least(0.4e-3) == pytest.approx(0.4, abs=1e-12)


@pytest.mark.parametrize("sizes", [LognormalSizes(0.25e-3, 0.3, 0.1e-3, 0.6e-3), UniformSizes(0.1e-3, 0.4e-3),
                                   DiscreteSizes((3e-4, 2e-4, 1e-4), (0.5, 0.3, 0.2))])
def test_volume_share_above_a_radius_against_sampling(sizes):
    r = sizes.radii_from_uniform(np.random.default_rng(4).random(400_000))
    v = r**3
    for cut in (0.15e-3, 0.2e-3, 0.3e-3):
        share = v[r >= cut].sum() / v.sum()
        assert sizes.volume_fraction_at_least(cut) == pytest.approx(share, abs=0.004)
    assert sizes.volume_fraction_at_least(sizes.r_min) == pytest.approx(1.0)
    assert sizes.volume_fraction_at_least(2 * sizes.r_max) == pytest.approx(0.0, abs=1e-15)


def test_generated_agglomerate_reports_its_mixing(tmp_path):
    data = {"radius": 2.5e-3, "mixing": {"radius_at_least": 0.3e-3, "volume_fraction": 0.6},
            "regions": [{"density": 0.56, "sizes": two_sizes(0.9)}, {"density": 0.56, "sizes": two_sizes(0.2)}]}
    agg = generate_agglomerate(MicrostructureModel.from_mapping(data), 3)
    write_agglomerate(agg, tmp_path / "agg")  # the folder gives back the same model, mixing checked
    again = read_agglomerate(tmp_path / "agg").model
    assert again.mixing == (0.3e-3, 0.6) and again.regions == agg.model.regions
    mixing = agg.properties["mixing"]
    v = agg.radii**3
    assert mixing["volume_fraction"] == pytest.approx(v[agg.radii >= 0.3e-3].sum() / v.sum(), rel=1e-12)
    assert mixing["volume_fraction_target"] == 0.6
    # each region ends one sphere short of its density: the share moves by at most a few spheres
    assert abs(mixing["volume_fraction"] - 0.6) < 4 * (0.5e-3 / 2.5e-3) ** 3 / 0.56


@pytest.mark.parametrize("change, message", [
    ({"volume_fraction": 0.2}, r"lies between 0\.3 and 0\.7"),
    ({"volume_fraction": 1.5}, r"in \[0, 1\]"),
    ({"radius_at_least": 0.6e-3}, "the same share"),  # no sphere that large in either region
    ({"radius_at_least": -1.0}, "> 0 m"),
    ({"fraction": 0.5}, "unknown"),
    ({"volume_fraction": "half"}, "number"),
])
def test_bad_mixing(change, message):
    data = paper_mapping(AgglomerateParameters(core_mixing=0.7))
    data["mixing"].update(change)
    with pytest.raises(ParameterError, match=message):
        MicrostructureModel.from_mapping(data)


def test_mixing_contradicting_given_radii_and_two_missing():
    data = paper_mapping(AgglomerateParameters(core_mixing=0.7))
    data["regions"][0]["outer_radius"] = 2e-3
    with pytest.raises(ParameterError, match="contradicts the regions"):
        MicrostructureModel.from_mapping(data)
    data["regions"][0]["outer_radius"] = AgglomerateParameters(core_mixing=0.7).resolved_core_radius()
    assert MicrostructureModel.from_mapping(data).mixing == (0.5e-3, 0.5)  # consistent: accepted
    three = paper_mapping(AgglomerateParameters(core_mixing=0.7))
    three["regions"].insert(0, {"density": 0.56, "sizes": two_sizes(1.0)})
    with pytest.raises(ParameterError, match="2 are missing"):
        MicrostructureModel.from_mapping(three)


def test_cli_refuses_an_unreachable_mixing(tmp_path, capsys):
    config = tmp_path / "m.toml"
    config.write_text('radius = 4e-3\nmixing = { radius_at_least = 0.5e-3, volume_fraction = 0.95 }\n'
                      '[[regions]]\ndensity = 0.56\nsizes = { kind = "discrete", radii = [0.5e-3, 0.25e-3], '
                      'volume_fractions = [0.9, 0.1] }\n[[regions]]\ndensity = 0.56\n'
                      'sizes = { kind = "discrete", radii = [0.5e-3, 0.25e-3], volume_fractions = [0.1, 0.9] }\n')
    capsys.readouterr()
    assert main(["generate", "--config", str(config), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no outer radius" in err[0]
    assert not (tmp_path / "x").exists()


def test_a_study_sweeps_the_overall_mixing():
    text = """
[study]
name = "mixing"
agglomerates = 1
directions = 1
[model]
radius = 4e-3
mixing = { radius_at_least = 0.5e-3, volume_fraction = 0.5 }
[[model.regions]]
density = 0.56
sizes = { kind = "discrete", radii = [0.5e-3, 0.25e-3], volume_fractions = [0.9, 0.1] }
[[model.regions]]
density = 0.56
sizes = { kind = "discrete", radii = [0.5e-3, 0.25e-3], volume_fractions = [0.1, 0.9] }
[sweep]
"mixing.volume_fraction" = [0.3, 0.5, 0.7]
"""
    plan = Study.from_mapping(tomllib.loads(text)).agglomerate_plan()
    core = [p.parameters.regions[0].outer_radius for p in plan]
    expected = [4e-3 * ((m - 0.1) / 0.8) ** (1 / 3) for m in (0.3, 0.5, 0.7)]
    assert core == pytest.approx(expected, rel=1e-12)
    assert all(math.isclose(p.parameters.mixing[1], m) for p, m in zip(plan, (0.3, 0.5, 0.7)))
