"""MUSEN's Hertz-Mindlin compiled (pair_style musen/hertz-mindlin, fix musen/wall): the
analytic contact cases, the energy the styles account for, their history across runs and
restart files, and LAMMPS errors for what they cannot do.

Two glass-like spheres of 1 mm (E = 1 GPa, nu = 0.3, 2500 kg/m^3) meet head on at 1 m/s:
Hertz's contact time 2.87 (m*^2 / (R* E*^2 v))^(1/5) and peak force
(4/3) E* sqrt(R*) delta_max^(3/2), delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), and the
restitution coefficient e that MUSEN's damping is built to give.
"""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

from lammps_cases import bpm_data, plugin_folder
from wrapper.run.lammps.loader import lmp_executable

HEAD = "plugin load ./musen_plugin.so\nunits si\natom_style bpm/sphere\nnewton off off\ncomm_modify vel yes\n"
D, DENSITY, E, NU = 1e-3, 2500.0, 1e9, 0.3
G = E / (2 * (1 + NU))
ESTAR = 1 / (2 * (1 - NU**2) / E)  # two spheres of the same material (MUSEN's formulas)
GSTAR = 1 / (2 * (2 - NU) / G)
EW, NUW = 200e9, 0.3
ESTAR_W = 1 / ((1 - NU**2) / E + (1 - NUW**2) / EW)
GSTAR_W = 1 / ((2 - NU) / G + (2 - NUW) / (EW / (2 * (1 + NUW))))
MASS = DENSITY * math.pi / 6 * D**3


def _lmp(folder, text: str, name: str = "in.test", check: bool = True) -> subprocess.CompletedProcess:
    (folder / name).write_text(text)
    out = subprocess.run([lmp_executable(), "-in", name, "-log", "log." + name], cwd=folder, capture_output=True,
                         text=True, timeout=300)
    if check:
        assert out.returncode == 0, (out.stdout + out.stderr)[-3000:]
    return out


def _table(path) -> np.ndarray:
    return np.loadtxt(path, comments="#", ndmin=2)


def _two(tmp_path, gap=1e-6, offset=0.0, v=0.5, w1=(0, 0, 0), w2=(0, 0, 0), name="two"):
    # the surfaces `gap` apart along the line of centres, the centres `offset` apart across
    half = 0.5 * math.sqrt((D + 2 * gap) ** 2 - offset**2)
    atoms = [(D, -half, 0.0, 0.0), (D, half, offset, 0.0)]
    vel = [(v, 0, 0, *w1), (-v, 0, 0, *w2)]
    return plugin_folder(tmp_path / name, "two.data", bpm_data(atoms, velocities=vel))


def _pair_deck(e=1.0, mu=0.0, mur=0.0, steps=12000, every=1, extra="") -> str:
    return HEAD + f"""read_data two.data
pair_style musen/hertz-mindlin
pair_coeff * * {ESTAR!r} {GSTAR!r} {e!r} {mu!r} {mur!r}
neighbor 1e-4 bin
timestep 2e-9
fix integrate all musen/nve
compute p all pair musen/hertz-mindlin
compute rot all erotate/sphere
variable ke equal ke
{extra}
fix out all print {every} "$(step) $(fx[1]:%.17g) $(vx[1]:%.17g) $(pe:%.17g) $(v_ke:%.17g) $(c_rot:%.17g) $(c_p[1]:%.17g) $(c_p[2]:%.17g) $(c_p[3]:%.17g) $(c_p[4]:%.17g)" file out.txt screen no
thermo 1000
run {steps}
"""


def _hertz(meff, reff, estar, v):
    tc = 2.87 * (meff**2 / (reff * estar**2 * v)) ** 0.2
    delta = (15 * meff * v**2 / (16 * estar * math.sqrt(reff))) ** 0.4
    return tc, 4 / 3 * estar * math.sqrt(reff) * delta**1.5


@pytest.mark.parametrize("e", [1.0, 0.5])
def test_a_head_on_collision_takes_hertz_time_force_and_musens_restitution(tmp_path, e):
    folder = _two(tmp_path)
    _lmp(folder, _pair_deck(e=e))
    t = _table(folder / "out.txt")
    force, v1 = t[:, 1], t[:, 2]
    tc, fmax = _hertz(MASS / 2, D / 4, ESTAR, 1.0)
    touching = np.flatnonzero(np.abs(force) > 0)
    assert touching[-1] < len(t) - 10  # the spheres have parted
    duration = (touching[-1] - touching[0] + 1) * 2e-9
    if e == 1.0:
        # Hertz's 2.87 is his integral to three digits; the step is 1/8000 of the contact
        assert duration == pytest.approx(tc, rel=2e-3)
        assert np.abs(force).max() == pytest.approx(fmax, rel=1e-4)
    else:
        assert duration > tc  # damping lengthens the contact
        assert np.abs(force).max() < fmax
    # MUSEN's damping coefficient is Tsuji's for Hertz: e to a few parts in 1e5
    assert -v1[-1] / 0.5 == pytest.approx(e, abs=5e-5)


def test_the_energy_lost_is_the_energy_the_pair_says_it_dissipated(tmp_path):
    # Oblique, spinning, sliding, with rolling resistance: all four sinks are at work.
    folder = _two(tmp_path, gap=1e-6, offset=0.3e-3, v=0.5, w1=(0, 0, 300), w2=(100, 0, 0))
    _lmp(folder, _pair_deck(e=0.5, mu=0.05, mur=0.1, steps=20000, every=50))
    t = _table(folder / "out.txt")
    pe, ke, rot, sinks = t[:, 3], t[:, 4], t[:, 5], t[:, 6:10]
    budget = pe + ke + rot + sinks.sum(axis=1)
    assert np.all(sinks[-1] > 0)
    # The damping and rolling sums only grow; the tangential spring's loss (sliding, and its
    # incremental spring's non-conservation: its work in the kicks less its stored
    # energy's change) carries velocity Verlet's small swing of that energy (2.3e-5 of
    # the initial energy, measured).
    grows = np.diff(sinks, axis=0)
    assert np.all(grows[:, [0, 1, 3]] >= 0)
    assert grows[:, 2].min() > -1e-4 * budget[0]
    # With every sink counted as the kicks do it, the energy is kept to what velocity
    # Verlet keeps over a contact of ~8000 steps (measured 1.0e-4; 2e-3 when the sums
    # used the half-step velocities and the geometric sliding loss), far below the
    # dissipated energy (a third of the initial).
    assert np.abs(budget / budget[0] - 1).max() < 3e-4
    assert sinks[-1].sum() > 0.3 * budget[0]


def test_a_run_in_pieces_is_the_run_in_one_piece(tmp_path):
    # MUSEN's damping and rolling use the half-step velocities; each run's setup gives the
    # last step's forces again instead of recomputing them from the full-step ones.
    folder = _two(tmp_path, offset=0.3e-3, w1=(0, 0, 300))
    deck = _pair_deck(e=0.5, mu=0.3, mur=0.1, steps=0).replace("run 0\n", "")
    dump = "write_dump all custom {} id x y z vx vy vz omegax omegay omegaz fx fy fz modify format float %.17g\n"
    _lmp(folder, deck + "run 12000\n" + dump.format("one.dump"), "in.one")
    _lmp(folder, deck + "run 3000\nrun 3000 pre no\nrun 3000\nrun 3000 pre no post no\n" + dump.format("four.dump"),
         "in.four")
    one = (folder / "one.dump").read_text().splitlines()[9:]
    four = (folder / "four.dump").read_text().splitlines()[9:]
    assert one == four


def test_a_restart_file_carries_the_contact_history_and_the_sums(tmp_path):
    folder = _two(tmp_path, offset=0.3e-3, w1=(0, 0, 300))
    deck = _pair_deck(e=0.5, mu=0.3, mur=0.1, steps=0).replace("run 0\n", "")
    dump = "write_dump all custom {} id x y z vx vy vz omegax omegay omegaz fx fy fz modify format float %.17g\n"
    # The restart falls in the middle of the contact (it starts near step 4000).
    _lmp(folder, deck + "run 9000\nrun 3000\n" + dump.format("full.dump") + 'print "SUMS $(c_p[1]:%.17g) $(c_p[3]:%.17g)"\n',
         "in.full")
    _lmp(folder, deck + "run 9000\nwrite_restart r.restart\n", "in.first")
    second = HEAD + f"""read_restart r.restart
neighbor 1e-4 bin
timestep 2e-9
fix integrate all musen/nve
compute p all pair musen/hertz-mindlin
run 3000
""" + dump.format("second.dump") + 'print "SUMS $(c_p[1]:%.17g) $(c_p[3]:%.17g)"\n'
    out = _lmp(folder, second, "in.second")
    full = (folder / "full.dump").read_text().splitlines()[9:]
    again = (folder / "second.dump").read_text().splitlines()[9:]
    # The last step's forces travel in the restart file too: its setup gives them again,
    # so the run goes on as if it had never stopped, to the bit.
    assert full == again
    sums_full = [line for line in (folder / "log.in.full").read_text().splitlines() if line.startswith("SUMS")][-1]
    sums_again = [line for line in out.stdout.splitlines() if line.startswith("SUMS")][-1]
    assert sums_full.split()[1:] == sums_again.split()[1:]
    assert float(sums_full.split()[1]) > 0


WALL = f"fix floor all musen/wall {ESTAR_W!r} {GSTAR_W!r} 0.5 0.3 0.1 plane z lo {-0.5e-3 + 1e-6!r}\n"
DUMP = "write_dump all custom {} id x y z vx vy vz omegax omegay omegaz fx fy fz modify format float %.17g\n"


def _on_floor(tmp_path):
    # the two spheres meeting while they rest on a floor pressed 1 um into them: the pair's
    # and the plane's history at work (musen_replay.h: which steps keep their forces)
    folder = _two(tmp_path, offset=0.3e-3, w1=(0, 0, 300))
    deck = _pair_deck(e=0.5, mu=0.3, mur=0.1, steps=0).replace("run 0\n", "") + WALL
    return folder, deck


def _dumped(folder, name):
    return (folder / name).read_text().splitlines()[9:]


def test_a_run_stopped_by_fix_halt_goes_on_to_the_bit(tmp_path):
    # A run that fix halt ends before its last step: the forces of the step it ended on are
    # kept all the same (where a fix halt exists, every step's are), and the next run's
    # setup gives them again.
    folder, deck = _on_floor(tmp_path)
    _lmp(folder, deck + "run 12000\n" + DUMP.format("one.dump"), "in.one")
    halted = deck + ("variable s equal step\nfix stop all halt 1 v_s >= 5000 error continue\nrun 12000\n"
                     'print "STOPPED $(step)"\nunfix stop\nrun 12000 upto\n')
    out = _lmp(folder, halted + DUMP.format("halted.dump"), "in.halted")
    assert "STOPPED 5000" in out.stdout
    assert _dumped(folder, "one.dump") == _dumped(folder, "halted.dump")


def test_a_restart_file_written_during_a_run_goes_on_to_the_bit(tmp_path):
    # `restart N` writes a file in the middle of a run: the forces of that step go with it.
    folder, deck = _on_floor(tmp_path)
    _lmp(folder, deck + "restart 5000 r.*.restart\nrun 12000\n" + DUMP.format("full.dump"), "in.full")
    second = HEAD + f"""read_restart r.5000.restart
neighbor 1e-4 bin
timestep 2e-9
fix integrate all musen/nve
{WALL}run 7000
""" + DUMP.format("second.dump")
    _lmp(folder, second, "in.second")
    assert _dumped(folder, "full.dump") == _dumped(folder, "second.dump")


def _plane_deck(e=1.0, mu=0.45, mur=0.0, steps=20000, vz=-0.5, vx=0.0, wy=0.0, gravity=0.0, every=1,
                zwall=-0.5e-3 - 1e-6, wall_velocity=None) -> str:
    moving = f" velocity {wall_velocity!r}" if wall_velocity is not None else ""
    return HEAD + f"""read_data one.data
pair_style musen/hertz-mindlin
pair_coeff * * {ESTAR!r} {GSTAR!r} 0.9 0.45 0.05
neighbor 1e-4 bin
timestep 2e-9
velocity all set {vx!r} 0 {vz!r}
variable wy equal {wy!r}
set atom 1 omega 0 {wy!r} 0
fix integrate all musen/nve
fix floor all musen/wall {ESTAR_W!r} {GSTAR_W!r} {e!r} {mu!r} {mur!r} plane z lo {zwall!r}{moving}
fix_modify floor energy yes
{"fix g all gravity " + repr(gravity) + " vector 0 0 -1" if gravity else ""}
compute rot all erotate/sphere
compute om all property/atom omegay
compute omr all reduce sum c_om
variable ke equal ke
fix out all print {every} "$(step) $(f_floor[3]:%.17g) $(vx[1]:%.17g) $(vz[1]:%.17g) $(c_omr:%.17g) $(f_floor[4]:%.0f) $(pe:%.17g) $(v_ke:%.17g) $(c_rot:%.17g) $(f_floor[7]:%.17g) $(f_floor[8]:%.17g) $(f_floor[9]:%.17g) $(f_floor[10]:%.17g) $(f_floor[5]:%.17g)" file out.txt screen no
thermo 1000
run {steps}
"""


def _one(tmp_path, name="one"):
    return plugin_folder(tmp_path / name, "one.data", bpm_data([(D, 0.0, 0.0, 0.0)]))


@pytest.mark.parametrize("e", [1.0, 0.6])
def test_a_sphere_on_a_plane_takes_hertz_time_force_and_restitution(tmp_path, e):
    folder = _one(tmp_path)
    _lmp(folder, _plane_deck(e=e, steps=25000))
    t = _table(folder / "out.txt")
    force, vz, touching = t[:, 1], t[:, 3], t[:, 5]
    tc, fmax = _hertz(MASS, D / 2, ESTAR_W, 0.5)  # the wall: infinite radius and mass
    contact = np.flatnonzero(touching > 0)
    assert contact[-1] < len(t) - 10
    if e == 1.0:
        assert (contact[-1] - contact[0] + 1) * 2e-9 == pytest.approx(tc, rel=2e-3)
        assert force.max() == pytest.approx(fmax, rel=1e-4)
    assert vz[-1] / 0.5 == pytest.approx(e, abs=5e-5)


def test_an_oblique_impact_slides_at_the_coulomb_limit(tmp_path):
    # Fast along the plane, slow onto it: the contact slides throughout, the tangential
    # impulse is mu_s times the normal one (damping off, e = 1), and the spin it gives is
    # that impulse times r over I (impulse-momentum).
    folder = _one(tmp_path)
    mu = 0.2
    _lmp(folder, _plane_deck(e=1.0, mu=mu, vz=-0.2, vx=2.0, steps=25000))
    t = _table(folder / "out.txt")
    vx, vz, wy = t[:, 2], t[:, 4 - 1], t[:, 4]
    dvz, dvx = vz[-1] - (-0.2), vx[-1] - 2.0
    assert dvz == pytest.approx(0.4, rel=1e-4)  # e = 1
    assert -dvx / dvz == pytest.approx(mu, rel=1e-3)
    inertia = 0.4 * MASS * (D / 2) ** 2
    assert wy[-1] == pytest.approx(-MASS * dvx * (D / 2) / inertia, rel=1e-3)
    assert t[-1, 11] > 0  # the energy lost to sliding is counted


def test_a_rolling_sphere_slows_by_the_rolling_torque(tmp_path):
    # A sphere rolling without slip under gravity on a plane: the rolling torque
    # mu_r m g r against its spin gives the deceleration mu_r g r^2 / (r^2 + I/m) = mu_r g / 1.4.
    folder = _one(tmp_path)
    r, g, mur = D / 2, 1000.0, 0.05  # a strong gravity, so the test is short
    v0 = 0.05
    settle = _plane_deck(e=0.3, mu=0.9, mur=mur, vz=0.0, vx=v0, wy=v0 / r, gravity=g, steps=200000, every=1000,
                         zwall=-r + (MASS * g / (4 / 3 * ESTAR_W * math.sqrt(r))) ** (2 / 3))
    _lmp(folder, settle)
    t = _table(folder / "out.txt")
    time = t[:, 0] * 2e-9
    late = time > 0.1e-3  # the first contact transients gone
    slope = np.polyfit(time[late], t[late, 2], 1)[0]
    assert slope == pytest.approx(-mur * g / 1.4, rel=0.02)
    # and it rolls: the contact point at rest
    assert np.abs(t[late, 2] - t[late, 4] * r).max() < 1e-3 * v0
    assert t[-1, 12] > 0  # rolling dissipation counted


def test_a_moving_plane_does_the_work_it_reports(tmp_path):
    # A sphere between a fixed floor and a plane moving down: the work the moving plane
    # reports is the integral of its force times its velocity.
    folder = _one(tmp_path)
    deck = _plane_deck(e=0.5, vz=0.0, steps=6000, every=1).replace(
        "plane z lo", f"plane z hi {0.5e-3 + 1e-6!r} velocity -0.5 plane z lo")
    # plane 1 (the moving one): f_floor[1..5]; plane 2: [6..10]
    deck = deck.replace(deck[deck.index("fix out all print"):deck.index("thermo 1000")],
                        'fix out all print 1 "$(step) $(f_floor[3]:%.17g) $(f_floor[5]:%.17g)" file out.txt screen no\n')
    _lmp(folder, deck)
    t = _table(folder / "out.txt")
    fz, work = t[:, 1], t[:, 2]  # the force of the moving plane on the sphere (down: < 0)
    expected = np.cumsum(fz * -0.5 * 2e-9)
    assert fz.min() < 0 and work[-1] > 0 and work[-1] == pytest.approx(expected[-1], rel=1e-9)


@pytest.mark.parametrize("line, message", [
    ("pair_coeff * * 1e9 4e8 1.5 0.3 0.1", "restitution coefficient e must be in (0, 1]"),
    ("pair_coeff * * -1e9 4e8 0.5 0.3 0.1", "E* must be > 0"),
    ("pair_coeff * * 1e9 4e8 0.5 -0.3 0.1", "mu_s must be >= 0"),
    ("pair_coeff * * 1e9 4e8 0.5 0.3", "pair_coeff I J E* G* e mu_s mu_r"),
    ("pair_coeff * * 1e9 4e8 0.5 0.3 0.1\nfix w all musen/wall 1e9 4e8 0.5 0.3 0.1 plane q lo 0", "x, y or z"),
    ("pair_coeff * * 1e9 4e8 0.5 0.3 0.1\nfix w all musen/wall 1e9 4e8 0.5 0.3 0.1", "no plane"),
    ("pair_coeff * * 1e9 4e8 0.5 0.3 0.1\nminimize 0 0 10 10", "cannot be minimized"),
])
def test_bad_coefficients_and_uses_get_lammps_errors(tmp_path, line, message):
    folder = _two(tmp_path)
    out = _lmp(folder, HEAD + "read_data two.data\npair_style musen/hertz-mindlin\n" + line
               + "\nfix integrate all musen/nve\nrun 10\n", check=False)
    assert out.returncode != 0
    assert message in out.stdout + out.stderr


def test_newton_pair_on_with_ghost_atoms_is_refused(tmp_path):
    folder = _two(tmp_path)
    deck = HEAD.replace("newton off off", "newton on off") + (
        "boundary p p p\nread_data two.data\npair_style musen/hertz-mindlin\npair_coeff * * 1e9 4e8 0.5 0.3 0.1\n"
        "fix integrate all musen/nve\nrun 10\n")
    out = _lmp(folder, deck.replace("boundary p p p\n", "").replace("units si\n", "units si\nboundary p p p\n"),
               check=False)
    assert out.returncode != 0 and "newton_pair off" in out.stdout + out.stderr
