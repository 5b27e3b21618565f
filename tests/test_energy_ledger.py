"""The dissipated energy of MUSEN's contact laws counted as the kicks do it (issue 32,
item 3; wrapper/run/lammps/plugin/musen_ledger.h).

MUSEN's rolling torque has the sign of the half-step spin: once a sphere's spin is smaller
than the half-kick the torque gives, the torque flips every step and the full-step spin
stays (chatter). The energy the torque takes out is then not |M| |w(n+1/2)| dt a step but
the work of its two half-kicks, M . w(n+1) dt. These cases have rolling resistance and
nothing else that dissipates (mu_s = 0: no tangential force; no normal motion), so the
rotational energy and the rolling sum must add up to the bit, apart from the two half-kicks
at the ends that belong to no whole step:

  E_rot(n) + D(n) = E_rot(0) + (dt/2) M0 . (w0 + w0_half)/2 - (dt/2) Mn . (wn + wn_half)/2

with w_half = w + (dt/2) M / I the next half-step spin, I = (2/5) m r^2.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from lammps_cases import PLUGIN_HEAD, bpm_data, plugin_folder
from wrapper.run.lammps.loader import lmp_executable

D = 1e-3                                 # m
MASS = 2500.0 * np.pi / 6 * D**3         # kg
INERTIA = 0.4 * MASS * (D / 2) ** 2      # kg m^2
DT = 1e-7                                # s
ESTAR, GSTAR = 1e9, 4e8                  # Pa
W0 = 3000.0                              # 1/s


def _lmp(folder, deck: str) -> np.ndarray:
    (folder / "in.deck").write_text(deck)
    out = subprocess.run([lmp_executable(), "-in", "in.deck", "-log", "none"], cwd=folder, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, (out.stdout + out.stderr)[-3000:]
    return np.loadtxt(folder / "out.txt", comments="#", ndmin=2)


RECORD = """compute rot all erotate/sphere
compute pw all property/atom omegax
compute pm all property/atom tqx
compute sw all reduce sum c_pw
compute sm all reduce sum c_pm
variable w equal c_sw
variable m equal c_sm
"""


def _squeezed_deck(overlap: float, mur: float, steps: int) -> str:
    # one sphere between two fixed planes, the same overlap with each: no net force, the
    # rolling torques of both planes against the spin about x
    z = D / 2 - overlap
    return PLUGIN_HEAD + f"""read_data one.data
pair_style zero 1e-3
pair_coeff * *
timestep {DT!r}
set atom 1 omega {W0!r} 0 0
fix integrate all musen/nve
fix walls all musen/wall {ESTAR!r} {GSTAR!r} 0.9 0.0 {mur!r} plane z lo {-z!r} plane z hi {z!r}
{RECORD}fix out all print 1 "$(step) $(c_rot:%.17g) $(v_w:%.17g) $(v_m:%.17g) $(f_walls[15]:%.17g) $(ke:%.17g)" file out.txt screen no
thermo 0
run {steps}
"""


def _pair_deck(overlap: float, mur: float, steps: int) -> str:
    # two spheres overlapping along y, held in place (fix setforce): the first spins about
    # x, the pair's rolling torque acts on it (the second does not spin: no torque, and
    # the sums over both spheres are the first one's)
    return PLUGIN_HEAD.replace("newton on off", "newton off off") + f"""read_data two.data
pair_style musen/hertz-mindlin
pair_coeff * * {ESTAR!r} {GSTAR!r} 0.9 0.0 {mur!r}
neighbor 1e-4 bin
timestep {DT!r}
set atom 1 omega {W0!r} 0 0
fix integrate all musen/nve
fix hold all setforce 0 0 0
compute pair all pair musen/hertz-mindlin
{RECORD}fix out all print 1 "$(step) $(c_rot:%.17g) $(v_w:%.17g) $(v_m:%.17g) $(c_pair[4]:%.17g) $(ke:%.17g)" file out.txt screen no
thermo 0
run {steps}
"""


def _check(table: np.ndarray) -> None:
    erot, w, m, dissipated, ke = (table[:, k] for k in range(1, 6))
    half = w + 0.5 * DT * m / INERTIA
    ends = 0.5 * DT * m[0] * (w[0] + half[0]) / 2 - 0.5 * DT * m * (w + half) / 2
    # the spin stops and chatters: the torque flips sign from one step to the next while
    # the spin stays (the case the half-step power overcounts)
    late = slice(len(w) // 2, None)
    assert (np.sign(m[late][1:]) != np.sign(m[late][:-1])).mean() > 0.9
    assert np.abs(w[late]).max() < 0.01 * W0
    assert np.ptp(erot[late]) < 1e-6 * erot[0]
    # the kicks' energy, to round-off, at every step
    np.testing.assert_allclose(erot + dissipated, erot[0] + ends, rtol=0, atol=1e-12 * erot[0])
    assert erot[-1] < 1e-4 * erot[0]  # the spin's energy is gone (the first half-kick's share: 2.5 %)
    assert np.abs(ke).max() < 1e-12 * erot[0]
    # what the half-step power would have counted over the chatter: far more
    wrong = np.cumsum(np.abs(m) * np.abs(w - 0.5 * DT * m / INERTIA)) * DT
    assert wrong[-1] > 1.5 * erot[0]


def test_a_wall_rolling_torque_takes_out_the_spin_energy_exactly(tmp_path):
    folder = plugin_folder(tmp_path, "one.data", bpm_data([(D, 0.0, 0.0, 0.0)]))
    _check(_lmp(folder, _squeezed_deck(overlap=1e-5, mur=0.1, steps=1000)))


def test_a_pair_rolling_torque_takes_out_the_spin_energy_exactly(tmp_path):
    gap = D - 2e-5
    folder = plugin_folder(tmp_path, "two.data", bpm_data([(D, 0.0, -gap / 2, 0.0), (D, 0.0, gap / 2, 0.0)]))
    _check(_lmp(folder, _pair_deck(overlap=2e-5, mur=0.1, steps=1000)))


@pytest.mark.parametrize("walls", [True, False], ids=["walls", "pair"])
def test_an_integrator_defined_later_gets_its_kick_predicted(tmp_path, walls):
    # The ledger settles at final_integrate, after the integrator's final kick. An
    # integrator defined again after the first run comes after the pair style's state fix
    # and the wall fix in the fix list: its kick is then predicted (v + dt f / 2m,
    # w + dt t / 2I). Same motion, same energies.
    if walls:
        folder = plugin_folder(tmp_path, "one.data", bpm_data([(D, 0.0, 0.0, 0.0)]))
        deck = _squeezed_deck(overlap=1e-5, mur=0.1, steps=1000)
    else:
        gap = D - 2e-5
        folder = plugin_folder(tmp_path, "two.data", bpm_data([(D, 0.0, -gap / 2, 0.0), (D, 0.0, gap / 2, 0.0)]))
        deck = _pair_deck(overlap=2e-5, mur=0.1, steps=1000)
    straight = _lmp(folder, deck)
    again = _lmp(folder, deck.replace("run 1000\n", "run 300\nunfix integrate\nfix integrate all musen/nve\nrun 700\n"))
    # the spin and its energy to the bit (the integrator has no state)
    np.testing.assert_array_equal(again[-1, [1, 2, 3]], straight[-1, [1, 2, 3]])
    # the rolling sum, with the kick predicted after step 300, to round-off
    assert again[-1, 4] == pytest.approx(straight[-1, 4], rel=1e-12)
    assert straight[-1, 4] > 0.9 * straight[0, 1]
