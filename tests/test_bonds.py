"""The bond network: volume formula, spanning tree, optimal threshold."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from conftest import paper_agglomerate
from wrapper.microstructure.bonds import bond_network, bond_volume


def test_bond_volume_against_monte_carlo():
    # Sample the cylinder between the centres; count points outside both spheres.
    rng = np.random.default_rng(0)
    r1, r2, rb, L = 1.0, 0.5, 0.2, 1.7
    n = 2_000_000
    s = rng.random(n) * L
    rho = rb * np.sqrt(rng.random(n))
    phi = rng.random(n) * 2 * np.pi
    p = np.stack([s, rho * np.cos(phi), rho * np.sin(phi)], axis=1)
    outside = (np.linalg.norm(p, axis=1) > r1) & (np.linalg.norm(p - [L, 0, 0], axis=1) > r2)
    mc = outside.mean() * math.pi * rb**2 * L
    exact = bond_volume(np.array([L]), np.array([r1]), np.array([r2]), np.array([rb]))[0]
    assert exact == pytest.approx(mc, rel=3e-3)


def test_touching_spheres_bond_is_only_the_rims():
    r, rb = 1.0, 0.4
    v = bond_volume(np.array([2 * r]), np.array([r]), np.array([r]), np.array([rb]))[0]
    z = math.sqrt(r**2 - rb**2)
    h = r - z
    assert v == pytest.approx(2 * (math.pi * rb**2 * h - math.pi * h**2 * (3 * r - h) / 3))
    assert v > 0


def _brute_force_volume(agg, l):
    """Binder volume of G(l) = {gap <= l} ∪ MST from scratch, with networkx."""
    import networkx as nx

    x, r, rb_ratio = agg.positions, agg.radii, agg.parameters.bond_radius_ratio
    n = len(r)
    g = nx.Graph()
    g.add_nodes_from(range(n))
    iu, ju = np.triu_indices(n, 1)
    length = np.linalg.norm(x[iu] - x[ju], axis=1)
    gap = length - r[iu] - r[ju]
    near = gap < 3 * r.max()  # far pairs are never MST edges in a dense packing
    for a, b, w in zip(iu[near], ju[near], gap[near]):
        g.add_edge(int(a), int(b), weight=float(w))
    tree = {tuple(sorted(e)) for e in nx.minimum_spanning_edges(g, data=False)}
    chosen = {tuple(p) for p in zip(iu[gap <= l], ju[gap <= l])} | tree
    pairs = np.array(sorted(chosen))
    i, j = pairs.T
    rb = rb_ratio * np.minimum(r[i], r[j])
    return bond_volume(np.linalg.norm(x[i] - x[j], axis=1), r[i], r[j], rb).sum(), len(pairs)


def test_threshold_is_optimal_and_network_matches_brute_force():
    from wrapper import AgglomerateParameters, generate_agglomerate

    agg = generate_agglomerate(AgglomerateParameters(radius=2e-3, core_mixing=0.3), 2)
    target = agg.parameters.binder * np.sum(4 / 3 * math.pi * agg.radii**3)
    volume, count = _brute_force_volume(agg, agg.threshold)
    assert count == len(agg.bonds)
    assert volume == pytest.approx(agg.bond_volumes.sum(), rel=1e-12)
    # Moving the threshold to any neighbouring step is no closer to the target.
    i, j = agg.bonds.T
    x, r = agg.positions, agg.radii
    iu, ju = np.triu_indices(len(r), 1)
    gaps = np.sort(np.linalg.norm(x[iu] - x[ju], axis=1) - r[iu] - r[ju])
    k = np.searchsorted(gaps, agg.threshold)
    for l in (gaps[k - 1], gaps[k + 1]):
        v, _ = _brute_force_volume(agg, l)
        assert abs(v - target) >= abs(volume - target)


def test_zero_binder_gives_spanning_tree():
    agg = paper_agglomerate(0.3, 11)
    net = bond_network(agg.positions, agg.radii, 0.0, 0.4)
    n = len(agg.radii)
    assert len(net.pairs) == n - 1
    assert net.threshold is None
    graph = coo_matrix((np.ones(n - 1), tuple(net.pairs.T)), shape=(n, n))
    assert connected_components(graph, directed=False)[0] == 1


def test_more_binder_more_bonds():
    agg = paper_agglomerate(0.3, 11)
    low = bond_network(agg.positions, agg.radii, 0.05, 0.4)
    high = bond_network(agg.positions, agg.radii, 0.2, 0.4)
    assert len(low.pairs) < len(high.pairs)
    assert low.threshold < high.threshold
    assert high.binder_volume / agg.radii.size > 0
    assert high.binder_volume == pytest.approx(high.target_volume, rel=1e-3)
