"""fix musen/rolling's cap (issue 32, part 6): MUSEN's constant rolling torque follows the
sign of the spin and, on a sphere it can stop within one step, chatters: the spin freezes
at an arbitrary value with the torque flipping every step (MUSEN does the same). With
``cap yes`` the torque at most stops the spin in a step: the spin falls to zero and stays.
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
    out = subprocess.run([lmp_executable(), "-in", "in.test", "-log", "none"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stdout[-1500:]
    return np.loadtxt(tmp_path / "spin.txt")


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


def test_the_cap_is_a_setting_of_the_compiled_rolling():
    from wrapper.deck.records import settings_identity
    from wrapper.deck.settings import SimulationSettings

    s = SimulationSettings.from_mapping({"profile": "granular"}).replace("contact", rolling_cap=True)
    assert s.contact.rolling_cap is True
    # MUSEN's contact law (the default) has its rolling resistance inside, without a cap
    with pytest.raises(ParameterError, match="MUSEN's contact law has no cap"):
        SimulationSettings().replace("contact", rolling_cap=True)
    with pytest.raises(ParameterError, match="rolling_cap applies"):
        SimulationSettings.from_mapping({"profile": "lammps", "contact": {"rolling_cap": True}})
    with pytest.raises(ParameterError, match="true or false"):
        SimulationSettings().replace("contact", rolling_cap="yes")
    # the default's run ids stay: a setting at its old value is no part of the identity
    assert "rolling_cap" not in settings_identity(SimulationSettings())["contact"]
