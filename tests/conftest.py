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


@pytest.fixture(scope="module")
def agg_dir(tmp_path_factory, request):
    """The SMALL agglomerate of seed 1 (tests/lammps_cases.py) as `generate` writes it, in a
    folder of the module's own (runs of the module go beside it)."""
    from lammps_cases import SMALL
    from wrapper.microstructure.io import write_agglomerate

    folder = tmp_path_factory.mktemp(request.module.__name__.removeprefix("test_")) / "agg"
    write_agglomerate(generate_agglomerate(SMALL, 1), folder)
    return folder


@pytest.fixture(params=[0.0, 0.3, 0.5, 1.0], ids=lambda m: f"mC={m}")
def core_mixing(request):
    return request.param


@pytest.fixture(params=[11, 12, 13], ids=lambda s: f"seed={s}")
def seed(request):
    return request.param
