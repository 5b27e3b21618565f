"""The general microstructure model (issue 17): size distributions per region, any
number of shells; the paper's model as its special case, byte for byte."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from wrapper.cli import main
from wrapper.errors import ParameterError
from wrapper.microstructure import AgglomerateParameters, generate_agglomerate
from wrapper.microstructure.distributions import DiscreteSizes, LognormalSizes, UniformSizes, size_distribution
from wrapper.microstructure.io import bonds_csv, particles_csv, read_agglomerate, write_agglomerate
from wrapper.microstructure.model import MicrostructureModel, Region
from wrapper.microstructure.parameters import number_fraction
from wrapper.microstructure.profiles import sphere_in_ball

LOGNORMAL = LognormalSizes(median=0.25e-3, sigma=0.3, r_min=0.1e-3, r_max=0.6e-3)


def digest(agg) -> str:
    return hashlib.sha256((particles_csv(agg) + bonds_csv(agg)).encode()).hexdigest()[:16]


# The paper's agglomerates as the generator gave them before the general model existed:
# only a deliberate change of a default may move these pins.
PINS = [
    (AgglomerateParameters(radius=2.5e-3, core_mixing=0.7), 1, "0b5906ae3863cfed"),
    (AgglomerateParameters(radius=2e-3, mixing=0.3, core_mixing=0.3, shell_mixing=0.3, core_radius=1.2e-3),
     5, "c4edc50fee03ca74"),
    (AgglomerateParameters(radius=2e-3, core_mixing=0.0), 2, "1a15c7206f0c5769"),
]


@pytest.mark.parametrize("params, seed, pin", PINS)
def test_paper_model_is_pinned_and_equals_its_general_form(params, seed, pin):
    paper = generate_agglomerate(params, seed)
    assert digest(paper) == pin
    general = generate_agglomerate(MicrostructureModel.from_parameters(params), seed)
    assert particles_csv(general) == particles_csv(paper)
    assert bonds_csv(general) == bonds_csv(paper)


def test_discrete_number_fractions_generalise_the_paper():
    sizes = DiscreteSizes((0.5e-3, 0.25e-3), (0.7, 1.0 - 0.7))  # the paper's m and 1 - m, exactly
    assert sizes.number_fractions()[0] == number_fraction(0.7, 0.5e-3, 0.25e-3)
    three = DiscreteSizes((3.0, 2.0, 1.0), (0.5, 0.3, 0.2))
    p = three.number_fractions()
    volume_share = p * np.array([27.0, 8.0, 1.0])
    assert volume_share / volume_share.sum() == pytest.approx([0.5, 0.3, 0.2])


@pytest.mark.parametrize("sizes", [LOGNORMAL, UniformSizes(0.1e-3, 0.4e-3),
                                   DiscreteSizes((3e-4, 2e-4, 1e-4), (0.5, 0.3, 0.2))])
def test_inverse_cdf_sampling_and_mean_volume(sizes):
    rng = np.random.default_rng(0)
    r = sizes.radii_from_uniform(rng.random(400_000))
    assert r.min() >= sizes.r_min and r.max() <= sizes.r_max
    v = 4 / 3 * math.pi * r**3
    assert v.mean() == pytest.approx(sizes.mean_sphere_volume(), rel=5 * v.std() / v.mean() / math.sqrt(len(v)))
    q = np.array([0.1, 0.5, 0.9])
    if isinstance(sizes, DiscreteSizes):  # a step CDF: the quantile is where it first reaches q
        assert np.all(sizes.cdf(sizes.quantile(q)) >= q)
        assert np.array_equal(sizes.quantile(q), np.quantile(r, q, method="inverted_cdf"))
    else:
        assert sizes.cdf(sizes.quantile(q)) == pytest.approx(q, abs=1e-9)
        assert np.quantile(r, q) == pytest.approx(sizes.quantile(q), rel=0.01)


def three_region_model(density=0.55) -> MicrostructureModel:
    return MicrostructureModel(
        radius=3e-3,
        regions=(Region(1.6e-3, density, DiscreteSizes((0.4e-3, 0.2e-3), (1.0, 0.0))),
                 Region(2.3e-3, density, DiscreteSizes((0.4e-3, 0.2e-3), (0.4, 0.6))),
                 Region(3e-3, density, LOGNORMAL)),
    )


@pytest.fixture(scope="module", params=[1, 2, 3], ids=lambda s: f"seed={s}")
def general(request):
    return generate_agglomerate(three_region_model(), request.param)


def test_no_overlap_containment_connectivity_binder(general):
    agg = general
    x, r = agg.positions, agg.radii
    pairs = cKDTree(x).query_pairs(2 * r.max(), output_type="ndarray")
    d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    assert np.all(d >= (r[pairs[:, 0]] + r[pairs[:, 1]]) * (1 - 1e-9))
    assert np.all(np.linalg.norm(x, axis=1) + r <= agg.radius * (1 + 1e-12))
    n = len(r)
    graph = coo_matrix((np.ones(len(agg.bonds)), tuple(agg.bonds.T)), shape=(n, n))
    assert connected_components(graph, directed=False)[0] == 1
    particle = float(np.sum(4 / 3 * math.pi * r**3))
    assert abs(agg.bond_volumes.sum() - 0.1 * particle) <= agg.bond_volumes.max()


def test_density_and_fractions_per_region(general):
    p = general.properties
    for row, region in zip(p["regions"], general.model.regions):
        # each region stops one sphere short of its density
        v_region = 4 / 3 * math.pi * (row["outer_radius"] ** 3 - row["inner_radius"] ** 3)
        assert region.density - 4 / 3 * math.pi * region.sizes.r_max**3 / v_region <= row["packing_density"]
        assert row["packing_density"] <= region.density
    shell1 = p["size_distribution"][1]
    # number of large spheres within 4 sigma of the binomial expectation
    mine = general.radii[general.region == 1]
    a = DiscreteSizes((0.4e-3, 0.2e-3), (0.4, 0.6)).number_fractions()[0]
    k, n = int(np.sum(mine == 0.4e-3)), len(mine)
    assert abs(k - a * n) <= 4 * math.sqrt(n * a * (1 - a))
    assert shell1["volume_fractions_target"] == [0.4, 0.6]
    outer = p["size_distribution"][2]
    assert outer["ks_distance"] < 1.36 * 2 / math.sqrt(outer["n_particles"])  # well inside a 0.1 % KS test


def test_radial_profile_volume_adds_up(general):
    prof = general.properties["radial_profile"]
    edges = np.array(prof["edges"])
    shell = np.diff(4 / 3 * math.pi * edges**3)
    total = float(np.sum(np.array(prof["packing_density"]) * shell))
    assert total == pytest.approx(general.properties["particle_volume"], rel=1e-9)
    assert prof["packing_density_target"][0] == pytest.approx(0.55)
    # the innermost bins lie in the core of large spheres only
    assert prof["median_radius"][0] == pytest.approx(0.4e-3)
    assert prof["median_radius_target"][0] == pytest.approx(0.4e-3)
    assert prof["median_radius_target"][-1] == pytest.approx(0.25e-3, rel=1e-3)


def test_sphere_in_ball_lens_against_monte_carlo():
    rng = np.random.default_rng(2)
    p = rng.random((400_000, 3)) * 2 - 1  # cube around a unit sphere at (0.9, 0, 0)
    inside_sphere = np.linalg.norm(p, axis=1) <= 1
    in_ball = np.linalg.norm(p + [0.9, 0, 0], axis=1) <= 1.2
    mc = 8 * np.mean(inside_sphere & in_ball)
    assert sphere_in_ball(np.array([0.9]), np.array([1.0]), 1.2)[0] == pytest.approx(mc, rel=0.01)


def test_folder_round_trip_and_cli(tmp_path):
    config = tmp_path / "m.toml"
    config.write_text(
        'radius = 2.5e-3\nseed = 4\n'
        '[[regions]]\nouter_radius = 1.2e-3\ndensity = 0.55\n'
        'sizes = { kind = "uniform", r_min = 0.15e-3, r_max = 0.3e-3 }\n'
        '[[regions]]\ndensity = 0.5\n'
        'sizes = { kind = "discrete", radii = [0.3e-3, 0.2e-3], volume_fractions = [0.5, 0.5] }\n'
    )
    assert main(["generate", "--config", str(config), "--out", str(tmp_path / "a")]) == 0
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["model"]["regions"][0]["sizes"]["kind"] == "uniform"
    assert "parameters" not in summary
    agg = read_agglomerate(tmp_path / "a")
    write_agglomerate(agg, tmp_path / "b")
    for name in ("particles.csv", "bonds.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    assert main(["plot", str(tmp_path / "a")]) == 0
    assert (tmp_path / "a" / "cut.png").stat().st_size > 0 and (tmp_path / "a" / "profile.png").stat().st_size > 0


BAD = [
    ({"kind": "discrete", "radii": [1e-4, 2e-4], "volume_fractions": [0.5, 0.4]}, "sum to 1"),
    ({"kind": "discrete", "radii": [1e-4, -2e-4], "volume_fractions": [0.5, 0.5]}, "> 0"),
    ({"kind": "uniform", "r_min": 3e-4, "r_max": 2e-4}, "smaller than r_max"),
    ({"kind": "lognormal", "median": 2e-4, "sigma": "0.3", "r_min": 1e-4, "r_max": 3e-4}, "number"),
    ({"kind": "gamma", "shape": 2}, "kind"),
    ({"kind": "uniform", "r_min": 1e-4, "r_max": 2e-4, "median": 1e-4}, "unknown"),
]


@pytest.mark.parametrize("sizes, message", BAD)
def test_bad_distributions(sizes, message):
    with pytest.raises(ParameterError, match=message):
        size_distribution(sizes)


def test_bad_models(tmp_path, capsys):
    ok = {"kind": "uniform", "r_min": 1e-4, "r_max": 2e-4}
    with pytest.raises(ParameterError, match="cannot lie inside its core"):
        MicrostructureModel.from_mapping({"radius": 2e-3, "regions": [
            {"outer_radius": 1.5e-3, "density": 0.5, "sizes": ok},
            {"outer_radius": 1.0e-3, "density": 0.5, "sizes": ok},
            {"density": 0.5, "sizes": ok}]})
    with pytest.raises(ParameterError, match="random close packing"):
        MicrostructureModel.from_mapping({"radius": 2e-3, "regions": [{"density": 0.7, "sizes": ok}]})
    with pytest.raises(ParameterError, match="must be the agglomerate radius"):
        MicrostructureModel.from_mapping({"radius": 2e-3, "regions": [
            {"outer_radius": 1.0e-3, "density": 0.5, "sizes": ok},
            {"outer_radius": 1.5e-3, "density": 0.5, "sizes": ok}]})
    with pytest.raises(ParameterError, match="only the last region"):
        MicrostructureModel.from_mapping({"radius": 2e-3, "regions": [
            {"density": 0.5, "sizes": ok}, {"density": 0.5, "sizes": ok}]})
    config = tmp_path / "c.toml"
    config.write_text('radius = 2e-3\ncore_mixing = 0.3\n[[regions]]\ndensity = 0.5\n'
                      'sizes = { kind = "uniform", r_min = 1e-4, r_max = 2e-4 }\n')
    capsys.readouterr()
    assert main(["generate", "--config", str(config), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "core_mixing" in err[0]
    assert not (tmp_path / "x").exists()


def test_general_model_compresses_and_analyses(tmp_path):
    # Every later stage takes a general model unchanged: a two-region lognormal
    # agglomerate through LAMMPS (a short run) and the analysis.
    from wrapper.analysis.run_analysis import analyze_run
    from wrapper.deck.settings import SimulationSettings
    from wrapper.run import compress

    model = MicrostructureModel(radius=0.8e-3, regions=(
        Region(0.4e-3, 0.55, DiscreteSizes((0.16e-3, 0.08e-3), (1.0, 0.0))),
        Region(0.8e-3, 0.55, LognormalSizes(0.08e-3, 0.3, 0.05e-3, 0.15e-3))))
    write_agglomerate(generate_agglomerate(model, 3), tmp_path / "agg")
    settings = SimulationSettings().replace("compression", speed=1.0, max_deformation=0.03)
    compress(tmp_path / "agg", tmp_path / "run", settings, progress=False)
    data = (tmp_path / "run" / "agglomerate.data").read_text()
    agg = read_agglomerate(tmp_path / "agg")
    assert f"{len(agg.radii)} atoms" in data
    result = analyze_run(tmp_path / "run")
    assert result.peak_force > 0


def test_one_to_ten_size_ratio_packs():
    # A 1:10 mixture: the neighbour search by size classes and the packing cope with it.
    model = MicrostructureModel(radius=0.8e-3, regions=(
        Region(0.8e-3, 0.5, DiscreteSizes((0.16e-3, 0.016e-3), (0.98, 0.02))),))
    agg = generate_agglomerate(model, 1)
    x, r = agg.positions, agg.radii
    assert np.sum(r == 0.016e-3) > 10 * np.sum(r == 0.16e-3)
    pairs = cKDTree(x).query_pairs(2 * r.max(), output_type="ndarray")
    d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    assert np.all(d >= (r[pairs[:, 0]] + r[pairs[:, 1]]) * (1 - 1e-9))
    assert np.all(np.linalg.norm(x, axis=1) + r <= 0.8e-3 * (1 + 1e-12))
    n = len(r)
    graph = coo_matrix((np.ones(len(agg.bonds)), tuple(agg.bonds.T)), shape=(n, n))
    assert connected_components(graph, directed=False)[0] == 1


def test_many_size_classes_do_not_underflow():
    radii = tuple(1e-5 * (1 + 0.1 * k) for k in range(40))
    sizes = DiscreteSizes(radii, (1 / 40,) * 40)
    p = sizes.number_fractions()
    share = p * np.asarray(radii) ** 3
    assert share / share.sum() == pytest.approx([1 / 40] * 40, rel=1e-9)
    # a radius of volume fraction 0 is never a quantile
    assert DiscreteSizes((1e-4, 2e-4, 3e-4), (0.0, 0.5, 0.5)).quantile(np.array([0.0]))[0] == 2e-4


def test_cli_lognormal_flag_makes_the_same_agglomerate_as_its_config(tmp_path):
    assert main(["generate", "--out", str(tmp_path / "flag"), "--seed", "2", "--radius", "1.5e-3",
                 "--lognormal", "0.15e-3", "0.3", "0.08e-3", "0.3e-3", "--density", "0.55"]) == 0
    config = tmp_path / "m.toml"
    config.write_text('radius = 1.5e-3\nseed = 2\n[[regions]]\ndensity = 0.55\n'
                      'sizes = { kind = "lognormal", median = 0.15e-3, sigma = 0.3, r_min = 0.08e-3, r_max = 0.3e-3 }\n')
    assert main(["generate", "--config", str(config), "--out", str(tmp_path / "cfg")]) == 0
    for name in ("particles.csv", "bonds.csv"):
        assert (tmp_path / "flag" / name).read_bytes() == (tmp_path / "cfg" / name).read_bytes()
    assert main(["generate", "--out", str(tmp_path / "bad"), "--uniform", "1e-4", "2e-4",
                 "--lognormal", "1e-4", "0.3", "0.5e-4", "2e-4"]) == 2
    assert not (tmp_path / "bad").exists()
