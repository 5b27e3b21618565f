"""coreshell: core-shell agglomerates from stochastic microstructure to breakage statistics.

The package follows the pipeline, one sub-package per stage:

``microstructure``
    Core-shell sphere packings (force-biased algorithm) and their bond networks.

Later stages (``deck``, ``run``, ``analysis``, ``statistics``, ``campaign``) build on it.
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
