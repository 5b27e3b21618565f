"""coreshell: core-shell agglomerates from stochastic microstructure to breakage statistics.

The package follows the pipeline, one sub-package per stage:

``microstructure``  core-shell sphere packings (force-biased algorithm) and bond networks
``deck``            LAMMPS decks from Jinja templates (bonded-particle model, platens)
``run``             running decks through the ``lammps`` module, recording what they write
``analysis``        fragments, breakage criterion, breakage deformation, force, energy
``statistics``      directions, mark correlation, means per agglomerate, the paper's figures
``campaign``        studies of thousands of runs: local pool or Dask, resumable
``validation``      the decks against the independent ``reference`` integrator

All quantities are in SI units (m, kg, s, N, J, Pa).
"""

from wrapper.errors import CoreShellError, DataError, PackingError, ParameterError
from wrapper.microstructure import (
    Agglomerate,
    AgglomerateParameters,
    PackingSettings,
    generate_agglomerate,
)

__all__ = [
    "Agglomerate",
    "AgglomerateParameters",
    "CoreShellError",
    "DataError",
    "PackingError",
    "PackingSettings",
    "ParameterError",
    "generate_agglomerate",
]

__version__ = "0.1.0"
