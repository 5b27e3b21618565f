"""Stage 1 of the pipeline: the stochastic microstructure (paper, Section 2).

``parameters``  the model's parameters and the paper's formulas (number fraction, r_C)
``initial``     initial overlapping configurations (steps 1 and 3)
``packing``     the force-biased packing in a spherical container (steps 2 and 4)
``bonds``       the bond network: threshold graph + spanning tree, optimal threshold
``agglomerate`` everything put together: :func:`generate_agglomerate`
``io``          particles.csv / bonds.csv / summary.json / LAMMPS-style dump
``plot``        planar cut through the centre (the paper's Figure 2)
``graph``       the bond network as a networkx.Graph (:func:`~wrapper.microstructure.graph.bond_graph`)
"""

from wrapper.microstructure.agglomerate import Agglomerate, generate_agglomerate
from wrapper.microstructure.parameters import AgglomerateParameters, NetworkSettings, PackingSettings

__all__ = ["Agglomerate", "AgglomerateParameters", "NetworkSettings", "PackingSettings", "generate_agglomerate"]
