"""Fragments and their size distribution on constructed cases whose fragments are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wrapper.analysis.fragment_sizes import fragment_report, fragment_velocity


def _case():
    # 12 equal spheres: a chain 0-1-2-3-4-5 (6 spheres), a ring 6-7-8-9 (4 spheres), a pair
    # 10-11 held by a bond that broke, so two single spheres; 9 bonds, 1 broken.
    radii = np.full(12, 1e-3)
    bonds = np.array([(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (6, 7), (7, 8), (8, 9), (10, 11)])
    intact = np.array([True] * 8 + [False])
    return radii, bonds, intact


def test_fragments_volumes_diameters_and_shares():
    radii, bonds, intact = _case()
    report = fragment_report("end", 1e-3, bonds, intact, radii, 2500.0)
    v1 = 4 / 3 * math.pi * 1e-9
    np.testing.assert_array_equal(report.n_spheres, [6, 4, 1, 1])
    np.testing.assert_allclose(report.volume, [6 * v1, 4 * v1, v1, v1], rtol=1e-14)
    np.testing.assert_allclose(report.mass, 2500.0 * report.volume, rtol=1e-14)
    # Volume-equivalent diameter: 6 spheres of 2 mm diameter make one of 2 * 6^(1/3) mm.
    np.testing.assert_allclose(report.diameter, 2e-3 * np.array([6, 4, 1, 1]) ** (1 / 3), rtol=1e-12)
    assert report.largest_share == pytest.approx(0.5)
    assert report.debris_share == pytest.approx(2 / 12)  # the two single spheres
    assert report.damage_ratio == pytest.approx(1 / 9)
    # Two fragments of >= 4 spheres, the largest 50 % <= 90 %: broken by the paper's criterion.
    assert report.n_fragments == 2 and report.broken
    assert set(report.labels[:6]) == {0} and set(report.labels[6:10]) == {1}
    d, q3 = report.distribution()
    np.testing.assert_allclose(q3, [1 / 12, 2 / 12, 6 / 12, 1.0], rtol=1e-12)
    assert np.all(np.diff(d) >= 0)


def test_intact_agglomerate_is_one_fragment_and_not_broken():
    radii, bonds, _ = _case()
    bonds = np.vstack([bonds, [(5, 6), (9, 10)]])
    report = fragment_report("end", 0.0, bonds, np.ones(len(bonds), bool), radii, 2500.0)
    assert report.n_fragments == 1 and not report.broken and report.largest_share == pytest.approx(1.0)
    assert report.debris_share == 0.0 and report.damage_ratio == 0.0
    assert report.to_dict()["size_distribution"]["q3"] == [1.0]


def test_fragment_velocity_is_its_centre_of_mass_velocity():
    radii, bonds, intact = _case()
    radii = radii.copy()
    radii[0] = 2e-3  # a heavier sphere in the chain
    report = fragment_report("end", 0.0, bonds, intact, radii, 1000.0)
    masses = 1000.0 * 4 / 3 * math.pi * radii**3
    v = np.zeros((12, 3))
    v[:6, 2] = [8.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    expected = (masses[:6] * v[:6, 2]).sum() / masses[:6].sum()
    np.testing.assert_allclose(fragment_velocity(report, 0, masses, v), [0.0, 0.0, expected], rtol=1e-14)
