"""Properties of generated agglomerates: the paper's Section 2 as assertions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from conftest import paper_agglomerate
from wrapper import AgglomerateParameters, generate_agglomerate
from wrapper.microstructure.agglomerate import CORE, SHELL
from wrapper.microstructure.parameters import number_fraction


def test_no_overlap_and_inside(core_mixing, seed):
    agg = paper_agglomerate(core_mixing, seed)
    x, r = agg.positions, agg.radii
    tree = cKDTree(x)
    pairs = tree.query_pairs(2 * r.max(), output_type="ndarray")
    gap = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1) - r[pairs[:, 0]] - r[pairs[:, 1]]
    r2 = agg.parameters.r_small
    assert gap.min() >= -1e-6 * r2
    # Every sphere inside the agglomerate: |x| + radius <= r.
    assert np.max(np.linalg.norm(x, axis=1) + r) <= agg.parameters.radius


def test_radii_are_exactly_two_sizes(core_mixing, seed):
    agg = paper_agglomerate(core_mixing, seed)
    p = agg.parameters
    assert set(np.unique(agg.radii)) <= {p.r_large, p.r_small}


def test_density_just_below_target(core_mixing, seed):
    agg = paper_agglomerate(core_mixing, seed)
    p = agg.parameters
    density = np.sum(4 / 3 * math.pi * agg.radii**3) / (4 / 3 * math.pi * p.radius**3)
    assert density == pytest.approx(agg.properties["packing_density"])
    assert density <= p.density
    # Core and shell each stop one sphere short of eta: at most one large sphere each.
    one_large = (p.r_large / p.radius) ** 3
    assert density > p.density - 2 * one_large


def _mixing(radii, r_large):
    v = radii**3
    return v[radii == r_large].sum() / v.sum()


def _mixing_tolerance(mixing, n, r_large, r_small):
    """Four standard deviations of the measured mixing ratio of n i.i.d. marked spheres."""
    a = number_fraction(mixing, r_large, r_small)
    if a in (0.0, 1.0):
        return 1e-12
    q = (r_large / r_small) ** 3
    # m = a q / (a q + 1 - a); delta method on the binomial fraction a.
    dm_da = q / (a * q + 1 - a) ** 2
    return 4 * dm_da * math.sqrt(a * (1 - a) / n)


def test_mixing_ratios_near_core_and_shell(core_mixing, seed):
    agg = paper_agglomerate(core_mixing, seed)
    p = agg.parameters
    for region, target, key in ((CORE, p.core_mixing, "core"), (SHELL, p.shell_mixing, "shell")):
        radii = agg.radii[agg.region == region]
        measured = _mixing(radii, p.r_large)
        assert measured == pytest.approx(agg.properties[f"mixing_ratio_{key}"])
        tol = _mixing_tolerance(target, len(radii), p.r_large, p.r_small)
        assert abs(measured - target) <= tol, (key, measured, target, tol)
    # By position the core boundary is blurred by the final packing but stays close.
    by_position = agg.properties["mixing_ratio_core_by_position"]
    assert abs(by_position - p.core_mixing) < 0.15


def test_core_spheres_start_in_core(core_mixing, seed):
    agg = paper_agglomerate(core_mixing, seed)
    # After step 4 a core sphere may have moved, but not far across the interface.
    d = np.linalg.norm(agg.positions[agg.region == CORE], axis=1)
    assert d.max() < agg.core_radius + 2 * agg.parameters.r_large


def test_network_connected_and_binder_volume(core_mixing, seed):
    agg = paper_agglomerate(core_mixing, seed)
    n = agg.n_particles
    i, j = agg.bonds.T
    graph = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    assert connected_components(graph, directed=False)[0] == 1
    p = agg.parameters
    particle_volume = np.sum(4 / 3 * math.pi * agg.radii**3)
    # Binder volume within one bond's volume of b x particle volume.
    assert abs(agg.bond_volumes.sum() - p.binder * particle_volume) <= agg.bond_volumes.max()
    assert agg.properties["binder_fraction"] == pytest.approx(p.binder, rel=2e-3)


def test_bond_geometry(core_mixing, seed):
    agg = paper_agglomerate(core_mixing, seed)
    i, j = agg.bonds.T
    assert np.all(i < j)
    assert len(np.unique(agg.bonds, axis=0)) == len(agg.bonds)
    r_b = agg.parameters.bond_radius_ratio * np.minimum(agg.radii[i], agg.radii[j])
    np.testing.assert_array_equal(agg.bond_radii, r_b)
    length = np.linalg.norm(agg.positions[i] - agg.positions[j], axis=1)
    np.testing.assert_allclose(agg.bond_lengths, length, rtol=1e-12)
    # Every pair within the threshold is bonded.
    gap = length - agg.radii[i] - agg.radii[j]
    assert gap.max() >= agg.threshold or agg.properties["n_bonds_tree_only"] > 0
    tree = cKDTree(agg.positions)
    pairs = tree.query_pairs(2 * agg.radii.max() + agg.threshold, output_type="ndarray")
    g = (
        np.linalg.norm(agg.positions[pairs[:, 0]] - agg.positions[pairs[:, 1]], axis=1)
        - agg.radii[pairs[:, 0]]
        - agg.radii[pairs[:, 1]]
    )
    within = {tuple(pq) for pq in pairs[g <= agg.threshold]}
    assert within <= {tuple(b) for b in agg.bonds}


def test_same_seed_same_agglomerate_other_seed_differs():
    p = AgglomerateParameters(radius=2e-3)
    a, b = generate_agglomerate(p, 5), generate_agglomerate(p, 5)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.bonds, b.bonds)
    c = generate_agglomerate(p, 6)
    assert a.n_particles != c.n_particles or not np.array_equal(a.positions, c.positions)


def test_seed_records():
    p = AgglomerateParameters(radius=2e-3)
    ss = np.random.SeedSequence(1234)
    a = generate_agglomerate(p, ss)
    assert a.seed == {"entropy": 1234, "spawn_key": []}
    rng = np.random.default_rng(7)
    state = rng.bit_generator.state
    b = generate_agglomerate(p, rng)
    assert b.seed == {"bit_generator_state": state}
    # The recorded state reproduces the agglomerate.
    rng2 = np.random.default_rng()
    rng2.bit_generator.state = state
    np.testing.assert_array_equal(generate_agglomerate(p, rng2).positions, b.positions)


def test_homogeneous_agglomerate_with_given_core_radius():
    p = AgglomerateParameters(radius=2.5e-3, core_mixing=0.5, core_radius=1.5e-3)
    agg = generate_agglomerate(p, 3)
    assert agg.core_radius == 1.5e-3
    assert abs(agg.properties["mixing_ratio"] - 0.5) < 0.15
