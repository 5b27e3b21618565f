"""The rolling cap (issue 32, part 6): MUSEN's constant rolling torque follows the sign of
the spin and, on a sphere it can stop within one step, chatters: the spin freezes at an
arbitrary value with the torque flipping every step (MUSEN does the same: it has no cap).
Capped, a sphere's rolling torques of a step at most stop its spin: the spin falls to zero
and stays. In fix musen/rolling (profile granular) ``cap yes``; in MUSEN's contact law (the
default) ``pair_style musen/hertz-mindlin rolling_cap yes`` and ``fix musen/wall ...
rolling_cap yes``, one cap over the sphere's contacts and the planes together.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from lammps_cases import PLUGIN_HEAD, bpm_data, plugin_folder
from wrapper.errors import ParameterError
from wrapper.run.lammps.loader import lmp_executable


def _spin(tmp_path, cap: bool) -> np.ndarray:
    # One glass sphere (r = 0.25 mm) pressed into a plane: a Hertz load of about 1 N at an
    # overlap of 1 um, spinning at 1000 1/s about x; no force moves it (no wall fix).
    plugin_folder(tmp_path, "one.data", bpm_data([(5e-4, 0.0, 0.0, 2.49e-4)], velocities=[(0, 0, 0, 1000, 0, 0)]))
    (tmp_path / "in.test").write_text(
        PLUGIN_HEAD + "read_data one.data\npair_style zero 1e-3\npair_coeff * *\nbond_style zero\nbond_coeff *\n"
        "timestep 1e-7\nfix nve all musen/nve\n"
        f"fix roll all musen/rolling 0.05 3.5e10 zlo 0.0 6e10{' cap yes' if cap else ''}\n"
        "compute om all property/atom omegax\ncompute w all reduce sum c_om\nvariable w equal c_w\n"
        "fix out all print 1 \"${w}\" file spin.txt screen no\nrun 20\n")
    return _run(tmp_path)


def _run(folder) -> np.ndarray:
    """LAMMPS on ``folder/in.test``; what it printed to spin.txt."""
    out = subprocess.run([lmp_executable(), "-in", "in.test", "-log", "none"], cwd=folder, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stdout[-1500:]
    return np.loadtxt(folder / "spin.txt")


def test_musens_rolling_torque_chatters_and_the_cap_stops_it(tmp_path):
    (tmp_path / "raw").mkdir()
    (tmp_path / "capped").mkdir()
    raw, capped = _spin(tmp_path / "raw", False), _spin(tmp_path / "capped", True)
    # MUSEN's: down by a constant step, past zero, then frozen at an arbitrary spin
    # (-160 1/s here) with the torque flipping sign every step
    assert raw[0] > raw[1] > raw[2] > 0.0 > raw[3]
    assert np.all(raw[3:] == raw[3]) and abs(raw[-1]) > 0.1 * raw[0]
    # capped: the same steps while the spin is large, then to zero (round-off) without
    # reversing, and zero it stays
    np.testing.assert_array_equal(capped[:3], raw[:3])
    assert np.all(np.abs(np.diff(np.abs(capped))) <= raw[0]) and np.all(np.diff(np.abs(capped)) <= 1e-12)
    assert np.all(capped[:4] > 0.0) and np.all(np.abs(capped[4:]) < 1e-12 * raw[0])


D = 1e-3  # m: the default model's cases
INERTIA = 0.4 * (2500.0 * np.pi / 6 * D**3) * (D / 2) ** 2


def _default_model(tmp_path, cap: bool, walls: bool) -> np.ndarray:
    """One sphere squeezed between two fixed planes (fix musen/wall) or two spheres pressed
    together and held (pair musen/hertz-mindlin, fix setforce), the first spinning about x
    at 3000 1/s, no friction: rolling resistance only. Rows: spin [1/s], torque [N m]."""
    flag = " rolling_cap yes" if cap else ""
    if walls:
        plugin_folder(tmp_path, "in.data", bpm_data([(D, 0.0, 0.0, 0.0)]))
        z = D / 2 - 1e-5
        model = (f"pair_style zero 1e-3\npair_coeff * *\n"
                 f"fix walls all musen/wall 1e9 4e8 0.9 0.0 0.1 plane z lo {-z!r} plane z hi {z!r}{flag}\n")
        head = PLUGIN_HEAD
    else:
        gap = D - 2e-5
        plugin_folder(tmp_path, "in.data", bpm_data([(D, 0.0, -gap / 2, 0.0), (D, 0.0, gap / 2, 0.0)]))
        model = (f"pair_style musen/hertz-mindlin{flag}\npair_coeff * * 1e9 4e8 0.9 0.0 0.1\nneighbor 1e-4 bin\n"
                 "fix hold all setforce 0 0 0\n")
        head = PLUGIN_HEAD.replace("newton on off", "newton off off")
    (tmp_path / "in.test").write_text(
        head + "read_data in.data\n" + model + "timestep 1e-7\nset atom 1 omega 3000 0 0\nfix nve all musen/nve\n"
        "compute om all property/atom omegax\ncompute w all reduce sum c_om\n"
        "compute tq all property/atom tqx\ncompute t all reduce sum c_tq\n"
        'fix out all print 1 "$(c_w:%.17g) $(c_t:%.17g)" file spin.txt screen no\nrun 200\n')
    return _run(tmp_path)


@pytest.mark.parametrize("walls", [True, False], ids=["walls", "pair"])
def test_musens_contact_law_with_the_cap_stops_the_spin(tmp_path, walls):
    (tmp_path / "raw").mkdir()
    (tmp_path / "capped").mkdir()
    raw = _default_model(tmp_path / "raw", False, walls)
    capped = _default_model(tmp_path / "capped", True, walls)
    w_raw, t_raw, w_cap, t_cap = raw[:, 0], raw[:, 1], capped[:, 0], capped[:, 1]
    # MUSEN's: the spin falls by 76 1/s a step, then freezes where the torque flips sign
    # every step
    stop = int(np.argmax(np.sign(t_raw[1:]) != np.sign(t_raw[:-1])))
    assert 10 < stop < 100 and abs(w_raw[-1]) > 1.0
    assert np.all(np.sign(t_raw[stop + 1:][1:]) != np.sign(t_raw[stop + 1:][:-1]))
    # capped: the same while the spin is large, then to zero without reversing, and it stays
    np.testing.assert_array_equal(w_cap[:stop - 1], w_raw[:stop - 1])
    assert np.all(w_cap >= -1e-9 * w_raw[0]) and np.all(np.diff(w_cap) <= 1e-9 * w_raw[0])
    assert np.all(np.abs(w_cap[stop + 2:]) < 1e-9 * w_raw[0])
    # never more than stops the spin in a step: |T| dt <= I |w| of the half-step spin
    assert np.abs(t_cap).max() <= np.abs(t_raw).max() * (1 + 1e-12)


def test_the_cap_is_a_setting_of_the_compiled_rolling():
    from wrapper.deck.records import settings_identity
    from wrapper.deck.settings import SimulationSettings

    s = SimulationSettings.from_mapping({"profile": "granular"}).replace("contact", rolling_cap=True)
    assert s.contact.rolling_cap is True
    # MUSEN's contact law (the default) caps its rolling torques in the pair and the walls
    s = SimulationSettings().replace("contact", rolling_cap=True)
    from wrapper import generate_agglomerate
    from wrapper.run.lammps.deck import render_deck
    from lammps_cases import SMALL

    agg = generate_agglomerate(SMALL, 1)
    text = render_deck(agg, s).setup
    assert "pair_style      musen/hertz-mindlin rolling_cap yes" in text
    assert text.count("rolling_cap yes") == 2  # the pair and the platens' fix
    assert "rolling_cap" not in render_deck(agg, SimulationSettings()).setup
    with pytest.raises(ParameterError, match="rolling_cap applies"):
        SimulationSettings.from_mapping({"profile": "lammps", "contact": {"rolling_cap": True}})
    with pytest.raises(ParameterError, match="true or false"):
        SimulationSettings().replace("contact", rolling_cap="yes")
    # the default's run ids stay: a setting at its old value is no part of the identity
    assert "rolling_cap" not in settings_identity(SimulationSettings())["contact"]
