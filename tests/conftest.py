"""Shared fixtures: agglomerates are generated once per session and reused."""

from __future__ import annotations

import functools

import pytest

from wrapper import AgglomerateParameters, generate_agglomerate

PAPER_CORE_RADIUS = 3.175e-3


@functools.lru_cache(maxsize=None)
def paper_agglomerate(core_mixing: float, seed: int):
    """The paper's Table 2 agglomerate (r = 4 mm) for one core mixing ratio."""
    core_radius = PAPER_CORE_RADIUS if core_mixing == 0.5 else None
    params = AgglomerateParameters(core_mixing=core_mixing, core_radius=core_radius)
    return generate_agglomerate(params, seed)


@pytest.fixture(params=[0.0, 0.3, 0.5, 1.0], ids=lambda m: f"mC={m}")
def core_mixing(request):
    return request.param


@pytest.fixture(params=[11, 12, 13], ids=lambda s: f"seed={s}")
def seed(request):
    return request.param
