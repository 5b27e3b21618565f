"""The paper's formulas and the validation of the parameters."""

from __future__ import annotations

import math

import pytest

from wrapper import AgglomerateParameters, PackingSettings, ParameterError
from wrapper.microstructure.parameters import core_radius_formula, number_fraction


def test_number_fraction_formula():
    # a = m r2^3 / (m r2^3 + (1 - m) r1^3); with r1 = 2 r2 and m = 0.5: 1 / (1 + 8).
    assert number_fraction(0.5, 0.5e-3, 0.25e-3) == pytest.approx(1.0 / 9.0)
    assert number_fraction(0.0, 0.5e-3, 0.25e-3) == 0.0
    assert number_fraction(1.0, 0.5e-3, 0.25e-3) == 1.0
    # Inverting gives the volume fraction back.
    a = number_fraction(0.3, 0.5e-3, 0.25e-3)
    assert a * 8 / (a * 8 + (1 - a)) == pytest.approx(0.3)


@pytest.mark.parametrize("core_mixing", [0.0, 0.1, 0.2, 0.3, 0.4, 0.6, 0.7, 0.8, 0.9, 1.0])
def test_paper_core_radius(core_mixing):
    # Section 3: m = 0.5, m_S = 1 - m_C gives (m - m_S)/(m_C - m_S) = 1/2, r_C ~ 3.175 mm.
    p = AgglomerateParameters(core_mixing=core_mixing)
    assert p.shell_mixing == pytest.approx(1.0 - core_mixing)
    assert p.resolved_core_radius() == pytest.approx(4e-3 * 0.5 ** (1 / 3))
    assert p.resolved_core_radius() == pytest.approx(3.175e-3, abs=5e-7)


def test_formula_one_recovers_overall_mixing():
    r, m, mc, ms = 4e-3, 0.4, 0.8, 0.1
    rc = core_radius_formula(r, m, mc, ms)
    assert (rc**3 * mc + (r**3 - rc**3) * ms) / r**3 == pytest.approx(m)


def test_equal_core_and_shell_need_core_radius():
    with pytest.raises(ParameterError, match="give core_radius"):
        AgglomerateParameters(core_mixing=0.5)
    p = AgglomerateParameters(core_mixing=0.5, core_radius=2e-3)
    assert p.resolved_core_radius() == 2e-3


def test_equal_core_and_shell_must_equal_overall():
    with pytest.raises(ParameterError, match="differs from mixing"):
        AgglomerateParameters(core_mixing=0.3, shell_mixing=0.3, core_radius=2e-3)


@pytest.mark.parametrize(
    "mixing, core_mixing, shell_mixing", [(0.5, 0.2, 0.4), (0.5, 0.9, 0.6), (0.1, 0.2, 0.3)]
)
def test_impossible_mixing_ratios(mixing, core_mixing, shell_mixing):
    with pytest.raises(ParameterError, match="outside \\(0, 1\\)"):
        AgglomerateParameters(mixing=mixing, core_mixing=core_mixing, shell_mixing=shell_mixing)


def test_core_radius_contradicting_formula():
    with pytest.raises(ParameterError, match="contradicts formula"):
        AgglomerateParameters(core_mixing=0.7, core_radius=2e-3)
    # The formula's own value is accepted.
    AgglomerateParameters(core_mixing=0.7, core_radius=4e-3 * 0.5 ** (1 / 3))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"r_small": 0.5e-3}, "smaller than r_large"),
        ({"r_small": 0.6e-3}, "smaller than r_large"),
        ({"r_small": -0.25e-3}, "r_small must be > 0"),
        ({"r_large": -1e-3}, "r_large must be > 0"),
        ({"radius": -4e-3}, "radius must be > 0"),
        ({"radius": 0.4e-3}, "smaller than radius"),
        ({"density": 0.8}, "random close packing"),
        ({"density": 0.0}, "density"),
        ({"binder": -0.1}, "binder"),
        ({"bond_radius_ratio": 1.5}, "bond_radius_ratio"),
        ({"core_mixing": 1.2}, "core_mixing"),
        ({"mixing": -0.1}, "mixing"),
        ({"radius": "4e-3"}, "must be a number"),
        ({"density": True}, "must be a number"),
        ({"binder": float("nan")}, "finite"),
    ],
)
def test_bad_values(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        AgglomerateParameters(**kwargs)


def test_core_too_small_for_its_spheres():
    # m close to m_S makes a tiny core that cannot hold a large sphere.
    with pytest.raises(ParameterError, match="smaller than the radius"):
        AgglomerateParameters(mixing=0.5, core_mixing=1.0, shell_mixing=0.4999)


def test_unknown_keys():
    with pytest.raises(ParameterError, match="unknown agglomerate parameter key"):
        AgglomerateParameters.from_mapping({"radius": 4e-3, "radiu": 1.0})
    with pytest.raises(ParameterError, match="unknown packing setting key"):
        PackingSettings.from_mapping({"tau": 1e-3})


def test_packing_settings_validation():
    with pytest.raises(ParameterError):
        PackingSettings(max_iterations=2.5)
    with pytest.raises(ParameterError):
        PackingSettings(core_containment="wall")
    with pytest.raises(ParameterError):
        PackingSettings(contraction_rate=0.0)


def test_defaults_are_table_2():
    p = AgglomerateParameters()
    assert (p.radius, p.density, p.r_large, p.r_small) == (4e-3, 0.56, 0.5e-3, 0.25e-3)
    assert (p.mixing, p.binder, p.bond_radius_ratio) == (0.5, 0.1, 0.4)
    assert math.isclose(p.shell_mixing, 1.0 - p.core_mixing)
