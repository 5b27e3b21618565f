"""Either kind of microstructure model, and reading one from a mapping.

``MicrostructureModel`` (``model``: regions with their own size distributions) and
``GradientModel`` (``gradient``: continuous radial profiles, built on the first) are the
two kinds; this module knows both, so neither imports the other back.
"""

from __future__ import annotations

from typing import Any, Mapping, Union

from wrapper.microstructure.gradient import GradientModel
from wrapper.microstructure.model import MicrostructureModel

#: Either kind of model: regions with their own distributions, or continuous gradients.
Model = Union[MicrostructureModel, GradientModel]


def model_from_mapping(data: Mapping[str, Any]) -> Model:
    """A model from a mapping: a gradient model when it has ``gradient``, else regions."""
    if isinstance(data, Mapping) and "gradient" in data:
        return GradientModel.from_mapping(data)
    return MicrostructureModel.from_mapping(data)
