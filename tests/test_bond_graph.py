"""The bond network as a networkx.Graph, and networkx as an independent oracle of the
package's own graph code (connectivity of the generated network, fragments of a run)."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from lammps_cases import SMALL
from wrapper import bond_graph, generate_agglomerate
from wrapper.analysis.fragments import fragment_labels, fragment_state


@pytest.fixture(scope="module")
def agg():
    return generate_agglomerate(SMALL, 4)


def test_the_graph_holds_the_network_with_its_attributes(agg):
    g = bond_graph(agg)
    assert g.number_of_nodes() == agg.n_particles and g.number_of_edges() == len(agg.bonds)
    assert nx.is_connected(g)  # the paper's network: threshold graph plus spanning tree
    k = int(agg.bonds[0, 0])
    assert g.nodes[k]["radius"] == agg.radii[k] and g.nodes[k]["region"] in ("core", "shell")
    assert g.nodes[k]["position"] == tuple(agg.positions[k])
    i, j = (int(v) for v in agg.bonds[3])
    assert g.edges[i, j]["length"] == pytest.approx(np.linalg.norm(agg.positions[i] - agg.positions[j]))
    assert g.edges[i, j]["radius"] == agg.bond_radii[3] and g.edges[j, i]["volume"] == agg.bond_volumes[3]
    total = sum(d["volume"] for _, _, d in g.edges(data=True))
    assert total == pytest.approx(float(np.sum(agg.bond_volumes)))


def test_fragments_are_the_connected_components_networkx_finds(agg):
    rng = np.random.default_rng(11)
    volumes = 4.0 / 3.0 * np.pi * agg.radii**3
    for share in (0.1, 0.4, 0.7, 0.9):
        cut = rng.random(len(agg.bonds)) < share
        broken = agg.bonds[cut][:, ::-1]  # (either order)
        g = bond_graph(agg, broken=broken)
        assert g.number_of_edges() == int((~cut).sum())
        labels = fragment_labels(agg.n_particles, agg.bonds[~cut])
        ours = {frozenset(np.flatnonzero(labels == k).tolist()) for k in np.unique(labels)}
        theirs = {frozenset(c) for c in nx.connected_components(g)}
        assert ours == theirs
        # the breakage criterion on networkx's components
        state = fragment_state(labels, volumes)
        big = [c for c in theirs if len(c) >= 4]
        largest = max(sum(volumes[list(c)]) for c in theirs) / volumes.sum()
        assert state.n_fragments == len(big)
        assert state.largest_fraction == pytest.approx(largest)
        assert state.broken == (len(big) >= 2 and largest <= 0.9 + 1e-9)
