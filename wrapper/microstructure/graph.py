"""The bond network as a ``networkx.Graph``, for a researcher's own analysis.

The package keeps the network as plain arrays (``Agglomerate.bonds`` and the per-bond
radius, length and volume), the way it computes with them; ``bond_graph`` hands the same
network to networkx, where centrality, shortest paths, cycles, k-core decompositions or a
drawing are one call away. Nodes are the particles.csv ids with ``position`` [m],
``radius`` [m] and ``region`` (``core``, ``shell``, ``shell2``, ...); edges carry the bond's
``radius`` [m], ``length`` [m] (centre distance) and ``volume`` [m^3] (of binder, as the
agglomerate's network settings define it). ``broken`` leaves out bonds a run broke
(``broken_bonds.csv``): the connected components of what is left are the run's fragments.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Iterable

import numpy as np

from wrapper.microstructure.model import region_name

if TYPE_CHECKING:
    import networkx

    from wrapper.microstructure.agglomerate import Agglomerate


def bond_graph(agg: "Agglomerate", broken: Iterable[tuple[int, int]] | np.ndarray | None = None) -> "networkx.Graph":
    """The bond network of ``agg`` as an undirected ``networkx.Graph`` (SI units), without
    the bonds in ``broken`` (pairs of particle ids, in either order)."""
    import networkx as nx

    n_regions = len(agg.model.bounds()) if agg.model is not None else 2
    graph = nx.Graph()
    graph.add_nodes_from(
        (k, {"position": tuple(float(c) for c in agg.positions[k]), "radius": float(agg.radii[k]),
             "region": region_name(int(agg.region[k]), n_regions)})
        for k in range(agg.n_particles))
    gone = set()
    if broken is not None:
        pairs = np.asarray(list(broken) if not isinstance(broken, np.ndarray) else broken, dtype=np.int64)
        gone = {(int(min(i, j)), int(max(i, j))) for i, j in pairs.reshape(-1, 2)}
    graph.add_edges_from(
        (int(i), int(j), {"radius": float(rb), "length": float(length), "volume": float(volume)})
        for (i, j), rb, length, volume in zip(agg.bonds, agg.bond_radii, agg.bond_lengths, agg.bond_volumes)
        if (int(min(i, j)), int(max(i, j))) not in gone)
    return graph
