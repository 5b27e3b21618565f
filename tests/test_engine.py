"""The one engine interface: decks as their parts, the driver's plan, the test geometry
shared by the engines, and engines that do not reach into each other."""

from __future__ import annotations

import ast
import dataclasses
import json
from pathlib import Path

import pytest

from lammps_cases import four_spheres
from wrapper.deck.geometry import compression_geometry, impact_geometry
from wrapper.deck.settings import SimulationSettings
from wrapper.fileio import json_text
from wrapper.microstructure.io import write_agglomerate
from wrapper.run.compress import compress
from wrapper.run.lammps.deck import render_blocks, render_deck, render_impact
from wrapper.run.lammps.driver import RunPlan
from wrapper.run.lammps.engine import compression_plan, impact_plan
from wrapper.run.templating import environment

RUN = Path(__file__).resolve().parents[1] / "wrapper" / "run"
QUICK = SimulationSettings.from_mapping({"compression": {"max_deformation": 0.02, "speed": 2.0, "early_stop": True}})


@pytest.mark.parametrize("render", [render_deck, render_impact])
def test_a_deck_file_is_its_parts(render):
    deck = render(four_spheres(), SimulationSettings())
    assert deck.text == deck.setup + deck.loop + deck.final
    # The setup runs nothing; the loop runs the chunks (the driver issues them itself).
    commands = [line.split()[0] for line in deck.setup.splitlines() if line and not line.startswith("#")]
    assert "run" not in commands and "run" in deck.loop
    assert f"run             {deck.chunk} post no" in deck.loop
    if render is render_impact:
        # The stop rule's check stands in the loop after every chunk; final after the loop.
        assert deck.check and deck.loop.count(deck.check) == 2 and deck.final.strip().startswith("# --- final ---")
        assert "write_dump" in deck.final
    else:
        assert deck.check == "" and deck.final == ""


def test_a_template_with_text_outside_its_blocks_is_refused():
    good = environment().from_string("{% block setup %}a\n{% endblock %}{% block loop %}b\n{% endblock %}")
    assert render_blocks(good, {}) == {"setup": "a\n", "loop": "b\n"}
    bad = environment().from_string("{% block setup %}a\n{% endblock %}stray\n{% block loop %}b\n{% endblock %}")
    with pytest.raises(ValueError, match="outside its blocks"):
        render_blocks(bad, {})


def test_the_plan_is_the_decks_parts_as_data():
    agg = four_spheres()
    deck = render_deck(agg, QUICK)
    plan = compression_plan(deck, QUICK.compression)
    assert (plan.chunk, plan.n_chunks, plan.check, plan.final) == (deck.chunk, deck.n_chunks, "", "")
    assert deck.text[:plan.setup_chars] == deck.setup and plan.early_stop_margin == QUICK.compression.early_stop_margin
    assert plan.measure.at(plan.steps) == plan.steps * deck.meta["timestep"] * deck.meta["speed"] / deck.meta["height"]
    impact = render_impact(agg)
    plan_i = impact_plan(impact)
    assert plan_i.stop_variable == "settled" and plan_i.check == impact.check and plan_i.final == impact.final
    for p in (plan, plan_i):  # what the MPI ranks read back from plan.json
        assert RunPlan.from_dict(json.loads(json_text(dataclasses.asdict(p)))) == p


def test_the_driver_runs_the_parts_not_the_comments(tmp_path):
    # plan.json in the run folder says what the driver issued: the deck's first setup_chars
    # characters, then the chunks; no comment of the deck is read.
    write_agglomerate(four_spheres(), tmp_path / "agg")
    record = compress(tmp_path / "agg", tmp_path / "run", QUICK, progress=False)
    plan = json.loads((tmp_path / "run" / "plan.json").read_text())
    text = (tmp_path / "run" / "in.compress").read_text()
    assert text[plan["setup_chars"]:].startswith("# --- run ---")
    assert record["steps_done"] % plan["chunk"] == 0 and record["steps_done"] <= plan["n_chunks"] * plan["chunk"]


def test_every_engine_uses_the_same_test_geometry():
    agg, settings = four_spheres(), SimulationSettings()
    g = compression_geometry(agg, settings, (0.3, -0.2, 0.9))
    deck = render_deck(agg, settings, (0.3, -0.2, 0.9))
    assert {k: deck.meta[k] for k in g.meta()} == g.meta()
    assert deck.chunk * deck.n_chunks == g.steps == deck.meta["steps"]
    gi = impact_geometry(agg, settings, (0.0, 1.0, 0.0))
    assert {k: v for k, v in render_impact(agg, settings, (0.0, 1.0, 0.0)).meta.items() if k in gi.meta()} == gi.meta()


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


@pytest.mark.parametrize("engine, other", [("lammps", "musen"), ("musen", "lammps")])
def test_no_engine_imports_the_other(engine, other):
    for path in (RUN / engine).rglob("*.py"):
        assert not any(n.startswith(f"wrapper.run.{other}") for n in _imports(path)), path


def test_the_engine_neutral_modules_import_no_engine():
    for name in ("engine", "folder", "datafile", "outputs", "templating", "compress", "impact"):
        assert not any(n.startswith(("wrapper.run.lammps", "wrapper.run.musen")) for n in _imports(RUN / f"{name}.py")), name
    for path in (RUN.parent / "deck").glob("*.py"):
        assert not any(n.startswith("wrapper.run") for n in _imports(path)), path
