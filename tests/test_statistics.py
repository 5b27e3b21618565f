"""Directions, the mark correlation estimator, per-agglomerate statistics and figures."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from wrapper.statistics import (
    agglomerate_means,
    angular_distance,
    default_bandwidth,
    directions,
    mark_correlation,
    mark_permutation_test,
    paired_interval,
    paired_ratio,
    relative_energy_statistics,
    spread_order,
    tolerance_verdict,
)
from wrapper.statistics.figures import figure5, figure6, figure7, figure8, write_table3
from wrapper.statistics.mark_correlation import epanechnikov


@pytest.mark.parametrize("n", [1, 20, 100, 500])
def test_directions_are_unit_vectors_on_the_half_sphere(n):
    d = directions(n)
    assert d.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert np.all(d[:, 2] >= 0)
    np.testing.assert_array_equal(d, directions(n))  # deterministic


@pytest.mark.parametrize("n", [20, 100])
def test_directions_cover_the_half_sphere_evenly(n):
    d = directions(n)
    # Every point of the half sphere is close to some direction.
    rng = np.random.default_rng(0)
    probe = rng.standard_normal((20000, 3))
    probe /= np.linalg.norm(probe, axis=1)[:, None]
    probe[:, 2] = np.abs(probe[:, 2])
    both = np.concatenate([d, -d])  # d and -d are the same experiment
    gap = angular_distance(probe[:, None, :], both[None, :, :]).min(axis=1).max()
    spacing = math.sqrt(2 * math.pi / n)  # side of the area per direction
    assert gap < 0.9 * spacing
    # Neighbours are neither clumped nor far apart.
    nn = np.sort(angular_distance(d[:, None, :], both[None, :, :]), axis=1)[:, 1]
    assert nn.min() > 0.5 * spacing and nn.max() < 1.5 * spacing
    # Equal-area spread: the mean of z over the half sphere is 1/2, the mean of x, y 0.
    np.testing.assert_allclose(d.mean(axis=0), [0, 0, 0.5], atol=1.0 / n)


def test_reflected_directions_are_symmetric():
    d = directions(50)
    both = np.concatenate([d, -d])
    np.testing.assert_allclose(both.sum(axis=0), 0.0, atol=1e-12)


@pytest.mark.parametrize("n", [7, 20, 100])
def test_spread_order_gives_nested_well_spread_subsets(n):
    points = directions(n)
    order = spread_order(points)
    assert sorted(order) == list(range(n)) and order[0] == 0
    for k in (2, 4, max(2, n // 3)):
        subset = points[order[:k]]
        axial = np.arccos(np.clip(np.abs(subset @ subset.T), 0.0, 1.0))
        np.fill_diagonal(axial, np.inf)
        fresh = directions(k)
        best = np.arccos(np.clip(np.abs(fresh @ fresh.T), 0.0, 1.0))
        np.fill_diagonal(best, np.inf)
        # as well spread as a fresh lattice of k points (within a third)
        assert axial.min() > 0.66 * best.min()


def test_angular_distance():
    x, y, z = np.eye(3)
    assert angular_distance(x, y) == pytest.approx(math.pi / 2)
    assert angular_distance(z, -z) == pytest.approx(math.pi)
    assert angular_distance(z, z) == 0.0
    small = np.array([0.0, 1e-9, 1.0]) / math.sqrt(1 + 1e-18)
    assert angular_distance(z, small) == pytest.approx(1e-9, rel=1e-6)


def brute_force_theta(points, marks, r, h):
    """The paper's formula, literally: ordered pairs i != j, Epanechnikov weights."""
    n = len(points)
    sw = swl = swll = swl2 = 0.0
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            dij = math.acos(max(-1.0, min(1.0, float(points[i] @ points[j]))))
            t = dij - r
            if abs(t) > h:
                continue
            k = 3 / (4 * h) * (1 - t * t / (h * h))
            sw += k
            swl += k * marks[i]
            swll += k * marks[i] * marks[j]
            swl2 += k * marks[i] ** 2
    if sw == 0:
        return math.nan
    mean = swl / sw
    return (swll / sw - mean**2) / abs(swl2 / sw - mean**2)


def test_estimator_equals_brute_force():
    rng = np.random.default_rng(3)
    d = directions(30)
    marks = rng.random(30) + d[:, 2]
    h = 0.4
    r = np.array([0.05, 0.3, 0.7, 1.2, 1.5])
    got = mark_correlation(d, marks, r, h)
    both = np.concatenate([d, -d])
    want = [brute_force_theta(both, np.concatenate([marks, marks]), rk, h) for rk in r]
    np.testing.assert_allclose(got, want, rtol=1e-10)
    # Without reflection as well.
    got = mark_correlation(d, marks, r, h, reflect_points=False)
    want = [brute_force_theta(d, marks, rk, h) for rk in r]
    np.testing.assert_allclose(got, want, rtol=1e-10, equal_nan=True)


def test_shuffled_marks_give_values_near_zero():
    d = directions(100)
    a = np.array([0.3, 0.5, 0.81])
    field = (d @ a) ** 2
    r = np.linspace(0.1, math.pi / 2, 30)
    rng = np.random.default_rng(0)
    runs = np.array([mark_correlation(d, rng.permutation(field), r) for _ in range(40)])
    assert np.abs(runs.mean(axis=0)).max() < 0.05


def test_smooth_field_gives_positive_values_at_small_angles():
    d = directions(100)
    a = np.array([0.3, 0.5, 0.81]) / np.linalg.norm([0.3, 0.5, 0.81])
    field = (d @ a) ** 2  # symmetric under d -> -d, like a compression result
    r = np.linspace(0, math.pi / 2, 50)
    theta = mark_correlation(d, field, r)
    assert theta[0] > 0.7
    assert theta[:5].min() > 0.5
    assert theta[0] > theta[15] > theta[30]


def test_permutation_test_detects_a_smooth_field_and_not_noise():
    d = directions(60)
    r = np.linspace(0.0, math.pi / 2, 25)
    smooth = 1.0 + (d @ np.array([0.3, 0.5, 0.81])) ** 2
    found = mark_permutation_test(d, smooth, r, np.random.default_rng(1), n_permutations=199)
    assert found["p_value"] <= 0.01 and found["statistic"] > 0.2
    assert np.all(found["envelope_low"] <= found["envelope_high"])
    p_noise = [mark_permutation_test(d, np.random.default_rng(s).random(60), r, np.random.default_rng(s + 100),
                                     n_permutations=99)["p_value"] for s in range(20)]
    # p-values of noise are (about) uniform: not all small
    assert np.mean(np.array(p_noise) <= 0.05) <= 0.25
    again = mark_permutation_test(d, smooth, r, np.random.default_rng(1), n_permutations=199)
    assert again["p_value"] == found["p_value"]  # the generator alone decides


def test_default_bandwidth_and_kernel():
    assert default_bandwidth(200) == pytest.approx(math.sqrt(4 * math.pi / 200))
    t = np.linspace(-1, 1, 20001)
    assert np.trapezoid(epanechnikov(t, 0.5), t) == pytest.approx(1.0, abs=1e-6)


def _table():
    rows = []
    energies = {0: [1.0, 2.0, 3.0], 1: [2.0, 2.0, 2.0, np.nan], 2: [4.0, 6.0, 8.0]}
    for agg, values in energies.items():
        for e in values:
            rows.append(dict(agglomerate=agg, core_mixing=0.1 * agg, mixing=0.5, radius=3e-3 if agg < 2 else 4e-3,
                             broken=not np.isnan(e), breakage_energy=e, breakage_force=2 * e,
                             deformation_at_breakage=0.1 * e, direction_x=0, direction_y=0, direction_z=1))
    return pd.DataFrame(rows)


def test_agglomerate_means():
    means = agglomerate_means(_table(), keep=("core_mixing",))
    assert list(means.agglomerate) == [0, 1, 2]
    assert list(means.breakage_energy) == [2.0, 2.0, 6.0]
    assert list(means.breakage_force) == [4.0, 4.0, 12.0]
    assert list(means.n_directions) == [3, 4, 3]
    assert list(means.n_broken) == [3, 3, 3]
    assert list(means.core_mixing) == [0.0, 0.1, 0.2]


def test_relative_energy_statistics():
    stats = relative_energy_statistics(_table(), group="radius")
    r3 = stats[stats.radius == 3e-3].iloc[0]
    rel = [0.5, 1.0, 1.5, 1.0, 1.0, 1.0]
    assert r3.minimum == 0.5 and r3.maximum == 1.5
    assert r3.variance == pytest.approx(np.var(rel, ddof=1))
    assert r3.n_agglomerates == 2 and r3.n_runs == 6
    r4 = stats[stats.radius == 4e-3].iloc[0]
    assert r4.minimum == pytest.approx(4 / 6) and r4.maximum == pytest.approx(8 / 6)


def test_figures_are_written(tmp_path):
    table = _table()
    means = agglomerate_means(table, keep=("core_mixing", "mixing"))
    for path in (figure5(means, tmp_path / "f5.png"), figure6(means, tmp_path / "f6.png", core_shell=means)):
        assert path.read_bytes()[:4] == b"\x89PNG"
    d = directions(40)
    e = np.linspace(1, 2, 40)
    e[3] = np.nan
    assert figure7(d, e, tmp_path / "f7.png").stat().st_size > 10_000
    r = np.linspace(0, math.pi / 2, 50)
    assert figure8(r, mark_correlation(d, np.nan_to_num(e, nan=1.5), r), tmp_path / "f8.png", 0.3).exists()
    csv, md = write_table3(relative_energy_statistics(table), tmp_path)
    assert csv.read_text().startswith("radius,minimum,maximum,variance")
    assert md.read_text().startswith("| radius | minimum |")


def test_paired_ratio_of_known_pairs():
    a = np.array([1.0, 2.0, 3.0, 4.0])
    exact = paired_ratio(a, 1.1 * a)  # every pair 10 % higher: no scatter left
    assert exact["ratio"] == pytest.approx(1.1) and exact["se"] == pytest.approx(0.0, abs=1e-15)
    assert exact["median"] == pytest.approx(1.1) and exact["max_dev"] == pytest.approx(0.1)
    b = np.array([1.2, 1.8, 3.3, 4.1])  # sum 10.4 over 10
    p = paired_ratio(a, b)
    resid = b - 1.04 * a
    assert p["ratio"] == pytest.approx(1.04)
    assert p["se"] == pytest.approx(np.std(resid, ddof=1) / (2.0 * 2.5))
    assert p["max_dev"] == pytest.approx(0.2) and p["n"] == 4
    assert np.isnan(paired_ratio(a[:1], b[:1])["se"])
    with pytest.raises(ValueError):
        paired_ratio(a, b[:3])


def test_tolerance_verdict_reads_the_student_t_interval():
    # 25 pairs: t(0.975, 24) = 2.064
    assert paired_interval(1.0, 0.01, 25) == pytest.approx((1.0 - 0.02064, 1.0 + 0.02064), abs=1e-5)
    assert tolerance_verdict(1.01, 0.01, 25) == "within"      # [0.989, 1.031] inside [0.95, 1.05]
    assert tolerance_verdict(0.97, 0.01, 25) == "undecided"   # [0.949, 0.991] reaches below 0.95
    assert tolerance_verdict(0.90, 0.02, 25) == "outside"     # [0.859, 0.941] wholly below
    assert tolerance_verdict(1.10, 0.02, 25) == "outside"
    assert tolerance_verdict(0.91, 0.034, 12) == "undecided"  # [0.835, 0.985] straddles 0.95
    # the same ratio and standard error from 2 pairs decide nothing (t = 12.7)
    assert tolerance_verdict(0.90, 0.02, 2) == "undecided"
    assert tolerance_verdict(1.0, float("nan"), 1) == "undecided"
    assert tolerance_verdict(0.97, 0.02, 25, tolerance=0.1) == "within"
    with pytest.raises(ValueError):
        tolerance_verdict(1.0, 0.01, 25, tolerance=0.0)
    with pytest.raises(ValueError):
        paired_interval(1.0, 0.01, 25, confidence=1.0)
