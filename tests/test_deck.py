"""Rendering the compression deck: snapshot, numbers only, physics of the coefficients."""

from __future__ import annotations

import math
import os
from pathlib import Path

import jinja2
import numpy as np
import pytest

from lammps_cases import four_spheres
from wrapper.deck.physics import bond_coefficients, effective_wall_modulus, rayleigh_timestep, rotation_to_z
from wrapper.run.lammps.deck import TEMPLATE, render_deck
from wrapper.run.templating import _template_dir, environment
from wrapper.deck.records import settings_identity
from wrapper.deck.settings import (
    BinderMaterial,
    ParticleMaterial,
    SimulationSettings,
    unit_direction,
)
from wrapper.errors import ParameterError

SNAPSHOTS = Path(__file__).parent / "snapshots"


@pytest.mark.parametrize("profile, suffix", [("default", ""), ("granular", ".granular"), ("lammps", ".lammps")])
def test_deck_matches_reviewed_snapshot(profile, suffix):
    deck = render_deck(four_spheres(), SimulationSettings.from_mapping({"profile": profile}), (0.3, -0.2, 0.9))
    for name, text in (("in.compress" + suffix, deck.text), ("agglomerate.data", deck.data)):
        path = SNAPSHOTS / name
        if os.environ.get("COREHELL_UPDATE_SNAPSHOTS"):
            path.write_text(text)
        assert text == path.read_text(), f"{name} differs from the reviewed snapshot"


@pytest.mark.parametrize("name", [TEMPLATE, "model.lmp.j2", "impact.lmp.j2"])
def test_every_template_output_is_filtered_to_a_number(name):
    # Static check of the LAMMPS templates: each {{ ... }} ends in the `num`, `num_row`
    # (a row of numbers, each through `num`) or `int` filter, or calls a macro of
    # model.lmp.j2 (checked the same way, its arguments rendered through `num` there).
    env = environment()
    source = (_template_dir() / name).read_text()
    ast = env.parse(source)
    macros = {m.name for m in env.parse((_template_dir() / "model.lmp.j2").read_text()).find_all(jinja2.nodes.Macro)}
    macros |= {m.name for m in ast.find_all(jinja2.nodes.Macro)}  # the template's own
    outputs = [node for out in ast.find_all(jinja2.nodes.Output) for node in out.nodes
               if not isinstance(node, jinja2.nodes.TemplateData)]
    assert outputs
    for node in outputs:
        if isinstance(node, jinja2.nodes.Call):
            called = node.node.attr if isinstance(node.node, jinja2.nodes.Getattr) else node.node.name
            assert called in macros, node
            assert all(isinstance(a, jinja2.nodes.Name) for a in node.args), node
        else:
            assert isinstance(node, jinja2.nodes.Filter) and node.name in ("num", "num_row", "int"), node


@pytest.mark.parametrize("bad", ["0.1; shell rm -rf /", "1e-3", b"1", None, float("nan"), True])
def test_text_cannot_enter_a_deck(bad):
    with pytest.raises(TypeError):
        environment().from_string("{{ x | num }}").render(x=bad)
    with pytest.raises(TypeError):  # nor through a row of numbers
        environment().from_string("{{ row | num_row }}").render(row=(1.0, bad, 2))


@pytest.mark.parametrize(
    "section, key, value",
    [
        ("compression", "speed", "0.1\nshell touch /tmp/pwned"),
        ("binder", "youngs_modulus", "4e8"),
        ("contact", "friction", [0.3]),
        ("compression", "early_stop", "yes"),
        ("compression", "dump_every", 1.5),
    ],
)
def test_settings_refuse_text(section, key, value):
    with pytest.raises(ParameterError):
        SimulationSettings().replace(section, **{key: value})


def test_unknown_settings_keys():
    with pytest.raises(ParameterError, match="unknown"):
        SimulationSettings.from_mapping({"compression": {"sped": 1.0}})
    with pytest.raises(ParameterError, match="unknown"):
        SimulationSettings.from_mapping({"platen": {}})


@pytest.mark.parametrize("bad", [(0, 0, 0), (1, 0), "z", (1, "a", 0)])
def test_bad_directions(bad):
    with pytest.raises(ParameterError):
        unit_direction(bad)


@pytest.mark.parametrize("d", [(0, 0, 1), (1, 0, 0), (0, 1, 0), (0, 0, -1), (1, 2, 3), (-0.3, 0.1, -0.9)])
def test_rotation_maps_direction_to_z(d):
    u = np.array(unit_direction(d))
    q = rotation_to_z(tuple(u))
    np.testing.assert_allclose(q @ u, [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(q @ q.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(q) == pytest.approx(1.0)


def test_identity_rotation_is_exact():
    assert np.array_equal(rotation_to_z((0.0, 0.0, 1.0)), np.eye(3))


def test_beam_mapping_and_limits():
    # bpm/rotational's coefficients (the lammps profile's bond, damped at 0.1 of critical)
    binder, particles = BinderMaterial(bond_model="bpm/rotational", breakage_rule="sum", damping_ratio=0.1), ParticleMaterial()
    rb, length, r = np.array([1e-4]), np.array([6e-4]), np.array([2.5e-4])
    c = bond_coefficients(rb, length, r, r, binder, particles)
    area, inertia = math.pi * 1e-8, math.pi * 1e-16 / 4
    g = 4e8 / (2 * 1.3)
    assert c.kr[0] == pytest.approx(4e8 * area / 6e-4)
    assert c.ks[0] == pytest.approx(g * area / 6e-4)
    assert c.kb[0] == pytest.approx(4e8 * inertia / 6e-4)
    assert c.kt[0] == pytest.approx(g * 2 * inertia / 6e-4)
    assert c.fcr[0] == pytest.approx(5e7 * area)
    assert c.tcb[0] == pytest.approx(5e7 * inertia / 1e-4)
    assert c.tct[0] == pytest.approx(5e7 * 2 * inertia / 1e-4)
    # Row order is LAMMPS's reading order: ... Fcr Fcs Tct Tcb ...
    row = c.rows()[0]
    assert row[6] == pytest.approx(c.tct[0]) and row[7] == pytest.approx(c.tcb[0])
    # Normal damping is the damping ratio times critical: 2 zeta sqrt(k m*).
    m = 2500 * 4 / 3 * math.pi * 2.5e-4**3
    assert c.gn[0] == pytest.approx(2 * 0.1 * math.sqrt(c.kr[0] * m / 2))


def test_rayleigh_timestep_of_paper_glass():
    # 0.25 mm glass sphere: about 2.7e-7 s.
    assert rayleigh_timestep(0.25e-3, ParticleMaterial()) == pytest.approx(2.74e-7, rel=0.01)


def test_wall_modulus_reproduces_glass_steel_contact():
    p, w = ParticleMaterial(), SimulationSettings().wall
    e_fix = effective_wall_modulus(p, w)
    e_star_lammps = e_fix / (2 * (1 - p.poisson_ratio**2))
    e_star = 1 / ((1 - 0.21**2) / 6e10 + (1 - 0.3**2) / 2.1e11)
    assert e_star_lammps == pytest.approx(e_star)


def test_deck_geometry_and_steps():
    agg = four_spheres()
    settings = SimulationSettings().replace("compression", speed=0.5, max_deformation=0.3)
    deck = render_deck(agg, settings, (0, 0, 1))
    m = deck.meta
    assert m["z_bottom"] == pytest.approx(np.min(agg.positions[:, 2] - agg.radii))
    assert m["z_top"] == pytest.approx(np.max(agg.positions[:, 2] + agg.radii))
    assert m["max_travel"] >= 0.3 * m["height"]
    assert m["max_travel"] < 0.3 * m["height"] + m["chunk"] * 0.5 * m["timestep"]
    assert m["steps"] == m["chunk"] * m["n_chunks"]
    assert m["timestep"] == pytest.approx(settings.compression.timestep_factor * min(m["timestep_rayleigh"], m["timestep_bonds"]))
    fixed = render_deck(agg, settings.replace("compression", timestep=1e-9), (0, 0, 1))
    assert fixed.meta["timestep"] == 1e-9
    assert "timestep        1e-09" in fixed.text


def test_twisting_and_tangential_damping_reach_every_contact_model(tmp_path):
    # The three granular models (sphere pairs and both platens) share the contact settings.
    default = render_deck(four_spheres(), SimulationSettings.from_mapping({"profile": "granular"})).text
    assert default.count("twisting marshall") == 3 and default.count("tangential mindlin NULL 1.0 ") == 3
    free = SimulationSettings.from_mapping({"profile": "granular",
                                            "contact": {"twisting_model": "none", "tangential_damping": 0.94}})
    text = render_deck(four_spheres(), free).text
    assert "twisting" not in text.replace("# Contacts: Hertz-Mindlin with restitution, sliding and twisting", "")
    assert text.count("tangential mindlin NULL 0.94 ") == 3
    # the defaults leave a run's identity as it was before these settings existed
    assert "twisting_model" not in settings_identity(SimulationSettings())["contact"]
    assert settings_identity(free)["contact"]["twisting_model"] == "none"
    with pytest.raises(ParameterError, match="twisting_model must be one of"):
        SimulationSettings.from_mapping({"contact": {"twisting_model": "sds"}})
    with pytest.raises(ParameterError, match="tangential_damping must be >= 0"):
        SimulationSettings.from_mapping({"contact": {"tangential_damping": -1.0}})
