"""The compiled styles checked the way LAMMPS checks its own force styles.

LAMMPS's ``unittest/force-styles`` (``test_bond_style.cpp``) runs every bond style on a
small molecule and checks: the forces, energy and stress of a run; newton_bond on and off
alike; a restart giving the forces of the step it was written at; a data file giving them
too; ``single()`` agreeing with ``compute()`` on isolated bonds; the forces the negative
gradient of the energy (``fix numdiff``). Here the same for ``bond_style musen/elastic``
(its state makes the data file lose something, which LAMMPS's own bonds do not), the
energy conservation of an undamped bonded pair over 1e5 steps, and briefly the pair style
``musen/hertz-mindlin`` where those checks apply to it. A bond broken with a special
weight of 0 and the unit dependence of MUSEN's rotation of the carried vectors are found
here too (documented in docs/plugin/bond_musen_elastic.md).

The bonded spheres are glass, 0.45 mm, bonds of 0.2 mm diameter, E = 4e8 Pa, G = 1.5e8 Pa,
dt = 1e-8 s (SI units, as coreshell runs them).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lammps_cases import InProcess

E, G, D = 4e8, 1.5e8, 2e-4
A, I = math.pi * D**2 / 4, math.pi * D**4 / 64
DT = 1e-8

# ------------------------------------------------------------------------------ a cluster
#: Five spheres in a periodic box [-2, 2] mm, the cluster across its x boundary (bonds with
#: a ghost end on one rank); bonds 1-2, 2-4 of type 1 (L0 = 0.5 mm: 1-2 starts stretched,
#: 2-4 compressed) and 2-3, 1-5 of type 2 (L0 NULL).
CLUSTER_ATOMS = [(1.60, 0.00, 0.00), (-1.90, 0.05, 0.00), (-1.40, 0.00, 0.08), (-1.90, 0.52, 0.03),
                 (1.62, -0.49, 0.05)]
CLUSTER_BONDS = [(1, 1, 2), (2, 2, 3), (1, 2, 4), (2, 1, 5)]
COEFFS = f"bond_coeff 1 {E!r} {G!r} {D!r} 5e-4 1e12 1e12\nbond_coeff 2 {E!r} {G!r} {D!r} NULL 1e12 1e12\n"


def _motion(n: int, seed: int, speed: float = 0.01, spin: float = 100.0) -> str:
    """``set`` commands giving atoms 1..n random velocities [m/s] and spins [1/s]."""
    rng = np.random.default_rng(seed)
    lines = []
    for k in range(1, n + 1):
        v, w = rng.uniform(-speed, speed, 3).tolist(), rng.uniform(-spin, spin, 3).tolist()
        lines.append(f"set atom {k} vx {v[0]!r} vy {v[1]!r} vz {v[2]!r}")
        lines.append(f"set atom {k} omega {w[0]!r} {w[1]!r} {w[2]!r}")
    return "\n".join(lines) + "\n"


def cluster(newton_bond: str = "off", seed: int = 3, moving: bool = True) -> str:
    text = (f"units si\natom_style bpm/sphere\nboundary p p p\nnewton on {newton_bond}\ncomm_modify vel yes\n"
            "region box block -0.002 0.002 -0.002 0.002 -0.002 0.002\n"
            "create_box 1 box bond/types 2 extra/bond/per/atom 3 extra/special/per/atom 3\n")
    text += "".join(f"create_atoms 1 single {x * 1e-3!r} {y * 1e-3!r} {z * 1e-3!r} units box\n"
                    for x, y, z in CLUSTER_ATOMS)
    text += ("set type 1 diameter 0.00045\nset type 1 density 2500\npair_style zero 6e-4\npair_coeff * *\n"
             "bond_style musen/elastic breakage none\n" + COEFFS)
    text += "".join(f"create_bonds single/bond {t} {i} {j}\n" for t, i, j in CLUSTER_BONDS)
    text += "velocity all set 0 0 0\n" + (_motion(len(CLUSTER_ATOMS), seed) if moving else "")
    text += (f"timestep {DT!r}\nfix 1 all musen/nve\n"
             "compute bl all bond/local engpot b5 b6 b7\ncompute sum all reduce sum c_bl[1] inputs local\n"
             "thermo_style custom step ebond c_sum\n")
    return text


def state(lmp: InProcess) -> dict[str, np.ndarray]:
    return {"x": lmp.atoms("x"), "f": lmp.atoms("f"), "torque": lmp.atoms("torque"),
            "ebond": np.array(lmp.thermo("ebond"))}


def test_a_run_conserves_momentum_and_angular_momentum_and_tallies_its_energy(tmp_path):
    lmp = InProcess(tmp_path)(cluster() + "run 200\n")
    f, torque, x = lmp.atoms("f"), lmp.atoms("torque"), lmp.atoms("x")
    # the cluster in one piece (it lies across the periodic boundary): each sphere at its
    # nearest image from sphere 1
    xu = x[0] + (x - x[0] + 0.002) % 0.004 - 0.002
    scale_f = np.abs(f).max()
    assert scale_f > 1e-3  # loaded (N): the bonds were stretched and sheared
    # every bond: F on one end, -F on the other
    assert np.abs(f.sum(axis=0)).max() <= 1e-12 * scale_f
    # and x_L x F + x_R x (-F) + T_L + T_R = 0 (the torques balance the force couple), in
    # unwrapped coordinates (the cluster lies across the periodic boundary)
    moment = (np.cross(xu, f) + torque).sum(axis=0)
    assert np.abs(moment).max() <= 1e-12 * (scale_f * 5e-4 + np.abs(torque).max())
    # the energy tallied by compute() is the sum of single()'s (LAMMPS: bond->energy == sum)
    assert lmp.thermo("ebond") > 0.0
    assert lmp.scalar("sum") == pytest.approx(lmp.thermo("ebond"), rel=1e-12)
    lmp.close()


def test_newton_bond_on_and_off_give_the_same_run(tmp_path):
    runs = {}
    for newton in ("off", "on"):
        lmp = InProcess(tmp_path / newton)(cluster(newton) + "run 300\n")
        runs[newton] = state(lmp)
        lmp.close()
    for key, value in runs["off"].items():
        # the same bonds, their ghost ends on one side or both: equal to round-off
        scale = np.abs(value).max()
        assert np.abs(runs["on"][key] - value).max() <= 1e-13 * scale, key


def test_a_restart_gives_the_forces_of_its_step_and_the_run_that_never_stopped(tmp_path):
    restart = tmp_path / "r.restart"
    first = InProcess(tmp_path, "log.first")(cluster() + f"run 150\nwrite_restart {restart}\nrun 0\n")
    written = state(first)
    first("run 150\n")
    full = state(first)
    first.close()
    again = InProcess(tmp_path, "log.again")(f"read_restart {restart}\npair_style zero 6e-4\npair_coeff * *\n"
                                             "fix 1 all musen/nve\nthermo_style custom step ebond\nrun 0\n")
    for key, value in state(again).items():
        assert np.array_equal(value, written[key]), key  # LAMMPS: restart_forces == init_forces
    again("run 150\n")
    for key, value in state(again).items():
        assert np.array_equal(value, full[key]), key
    again.close()


def test_a_data_file_keeps_the_coefficients_and_the_unloaded_bonds(tmp_path):
    """At step 0 (no state yet) a data file gives the forces of the original (LAMMPS's
    data_forces == init_forces). Later it keeps the normal springs of the bonds with a
    numeric L0 and nothing else: the state (shear, torsion, bending) and the initial
    lengths of L0 NULL are lost, and write_data says so."""
    read = ("units si\natom_style bpm/sphere\nboundary p p p\nnewton on off\ncomm_modify vel yes\n"
            "bond_style musen/elastic breakage none\npair_style zero 6e-4\nread_data {}\npair_coeff * *\n"
            "compute bl all bond/local engpot b5 b6 b7\n"
            "thermo_style custom step ebond\nrun 0\n")
    original = InProcess(tmp_path, "log.original")(cluster() + f"run 0\nwrite_data {tmp_path / 'zero.data'}\n")
    at_zero = state(original)
    original("compute ends all property/local batom1 btype\nrun 200\n")
    parts, types = original.local("bl"), original.local("ends")[:, 1]
    normal_of_type1 = float(sum(p[0] - p[1:].sum() for p, t in zip(parts, types) if t == 1))
    assert parts[:, 1:].sum() > 0.0 and normal_of_type1 > 0.0
    original(f"write_data {tmp_path / 'later.data'}\n")
    log = original.close()
    assert "write_data keeps the musen/elastic coefficients but not the bonds' state" in log
    assert "and the initial lengths of the bonds with L0 NULL" in log

    zero = InProcess(tmp_path, "log.zero")(read.format(tmp_path / "zero.data"))
    for key in ("f", "torque", "ebond"):
        assert np.array_equal(state(zero)[key], at_zero[key]), key
    zero.close()
    later = InProcess(tmp_path, "log.later")(read.format(tmp_path / "later.data"))
    assert np.all(later.local("bl")[:, 1:] == 0.0)  # no shear, torsion, bending
    assert later.thermo("ebond") == pytest.approx(normal_of_type1, rel=1e-9)  # type 2 restarts unstretched
    later.close()


# ------------------------------------------------------------------- single() and compute()
#: The four spheres of pairs(), as created [m].
INITIAL = np.array([[0.0010, -0.00020, 0.00010], [0.0013, 0.00015, -0.00010], [-0.0010, 0.00020, 0.00010],
                    [-0.0014, -0.00005, -0.00012]])


def pairs(seed: int) -> str:
    """Two isolated bonds (atoms 1-2 and 3-4, as LAMMPS's single test), types 1 and 2, every
    sphere moving and spinning."""
    return ("units si\natom_style bpm/sphere\nnewton on off\ncomm_modify vel yes\n"
            "region box block -0.002 0.002 -0.002 0.002 -0.002 0.002\n"
            "create_box 1 box bond/types 2 extra/bond/per/atom 1 extra/special/per/atom 1\n"
            "create_atoms 1 single 0.0010 -0.00020 0.00010 units box\n"
            "create_atoms 1 single 0.0013 0.00015 -0.00010 units box\n"
            "create_atoms 1 single -0.0010 0.00020 0.00010 units box\n"
            "create_atoms 1 single -0.0014 -0.00005 -0.00012 units box\n"
            "set type 1 diameter 0.00045\nset type 1 density 2500\npair_style zero 6e-4\npair_coeff * *\n"
            "bond_style musen/elastic breakage none\n" + COEFFS
            + "create_bonds single/bond 1 1 2\ncreate_bonds single/bond 2 3 4\nvelocity all set 0 0 0\n"
            + _motion(4, seed, speed=0.05, spin=400.0) + f"timestep {DT!r}\nfix 1 all musen/nve\n"
            "compute bl all bond/local dist engpot force b1 b2 b3 b4 b5 b6 b7\n"
            "compute ends all property/local batom1 batom2 btype\nthermo_style custom step ebond\n")


def check_single(lmp: InProcess) -> None:
    x, f, torque = lmp.atoms("x"), lmp.atoms("f"), lmp.atoms("torque")
    values, ends = lmp.local("bl"), lmp.local("ends")
    assert len(values) == 2
    assert values[:, 1].sum() == pytest.approx(lmp.thermo("ebond"), rel=1e-12)
    for (dist, engpot, force, fn, ft, mn, mt, e_t, e_tw, e_b), (a1, a2, btype) in zip(values, ends):
        left, right = int(min(a1, a2)) - 1, int(max(a1, a2)) - 1  # MUSEN's left: the lower ID
        b = x[left] - x[right]
        r = np.linalg.norm(b)
        n = b / r
        assert dist == pytest.approx(r, rel=1e-14)
        assert force == pytest.approx(-fn, rel=1e-14)  # LAMMPS's central force: repulsion positive
        # what compute() applied: F_n + F_t on the left sphere, -(F_n + F_t) on the right
        assert np.allclose(f[right], -f[left], rtol=0, atol=1e-15 * np.abs(f[left]).max())
        f_n = fn * -n  # tension pulls the left sphere towards the right one
        f_t = f[left] - f_n
        assert np.linalg.norm(f_t) == pytest.approx(ft, rel=1e-9)
        # the tangential force lies across the bond, but for a little: the carried overlap does
        # not turn with the bond (MUSEN's rotation is L0^2 times the bond's turn, see below)
        assert abs(np.dot(f_t, n)) <= 1e-2 * ft
        # torques: T_L + T_R = -2 rAC x F_t = -b x F_t; T_L - T_R = 2 (M_n + M_t)
        couple = torque[left] + torque[right]
        assert np.allclose(couple, -np.cross(b, f_t), rtol=0, atol=1e-9 * np.linalg.norm(couple))
        # the torsion moment along the bond, the bending moment across it (for a little, as
        # the overlap: the carried moments do not turn with the bond)
        moment = 0.5 * (torque[left] - torque[right])
        along = abs(np.dot(moment, n))
        assert along == pytest.approx(mn, abs=1e-2 * np.linalg.norm(moment))
        assert np.linalg.norm(moment - np.dot(moment, n) * n) == pytest.approx(mt, abs=1e-2 * np.linalg.norm(moment))
        # the energies: the four springs, load^2 / (2 k), engpot their sum; L0 of type 1 is
        # 0.5 mm, that of a bond of type 2 (NULL) follows from its normal force
        length0 = 5e-4 if btype == 1 else E * A * r / (fn + E * A)
        if btype == 2:
            assert length0 == pytest.approx(np.linalg.norm(INITIAL[left] - INITIAL[right]), rel=1e-9)
        kt, ktor, kb = G * A / length0, 2 * G * I / length0, E * I / length0
        assert e_t == pytest.approx(ft**2 / (2 * kt), rel=1e-9)
        assert e_tw == pytest.approx(mn**2 / (2 * ktor), rel=1e-9)
        assert e_b == pytest.approx(mt**2 / (2 * kb), rel=1e-9)
        assert fn == pytest.approx(E * A * (r - length0) / length0, rel=1e-9)
        assert engpot - e_t - e_tw - e_b == pytest.approx(0.5 * E * A / length0 * (r - length0) ** 2, rel=1e-6)


def test_single_agrees_with_what_compute_applies(tmp_path):
    lmp = InProcess(tmp_path)(pairs(11) + "run 400\n")
    check_single(lmp)
    # LAMMPS's single test moves the atoms and evaluates again: a setup (run 0) does not
    # advance the state, the forces are those of the state at the new positions
    for seed in (23456, 456963):
        lmp(f"displace_atoms all random 2e-6 2e-6 2e-6 {seed} units box\nrun 0\n")
        check_single(lmp)
    lmp.close()


def test_the_normal_force_is_the_gradient_of_the_energy(tmp_path):
    """fix numdiff: -dE/dx by central differences against the forces. With the spheres at
    rest the carried state stays zero (its increments are velocities), so the bond is its
    normal springs, and those are conservative: a numeric L0 and L0 NULL alike."""
    lmp = InProcess(tmp_path)(cluster(moving=False) + "unfix 1\nrun 0\n"
                              "displace_atoms all random 2e-6 2e-6 2e-6 4711 units box\n"
                              "fix diff all numdiff 1 1e-10\nrun 1\n")
    f = lmp.atoms("f")
    numeric = lmp.atoms("f_diff")
    assert np.abs(f).max() > 1e-3
    assert np.abs(numeric - f).max() <= 1e-6 * np.abs(f).max()
    lmp.close()


# ------------------------------------------------------------------- energy conservation
MASS = 2500 * math.pi / 6 * 0.00045**3
INERTIA = 0.4 * MASS * 0.000225**2
L0 = 5e-4


def pair_frequencies() -> dict[str, float]:
    """The angular frequencies [1/s] of the linearised bonded pair along x (sphere 1 at 0 =
    MUSEN's left, sphere 2 at L0): stretch (reduced mass m/2), torsion and pure bending
    (opposite spins, relative moment of inertia I_s/2), and the two shear-bending modes in
    a plane, from V = k_s (y1 - y2 + L0/2 (th1 + th2))^2 / 2 + k_b (th1 - th2)^2 / 2."""
    kn, ks, ktor, kb = E * A / L0, G * A / L0, 2 * G * I / L0, E * I / L0
    grad_s = np.array([1.0, -1.0, L0 / 2, L0 / 2])
    grad_b = np.array([0.0, 0.0, 1.0, -1.0])
    stiffness = ks * np.outer(grad_s, grad_s) + kb * np.outer(grad_b, grad_b)
    masses = np.array([MASS, MASS, INERTIA, INERTIA])
    eig = np.linalg.eigvalsh(stiffness / np.sqrt(np.outer(masses, masses)))
    shear = np.sqrt(eig[eig > 1e-6 * eig.max()])
    return {"stretch": math.sqrt(2 * kn / MASS), "twist": math.sqrt(2 * ktor / INERTIA),
            "bend": math.sqrt(2 * kb / INERTIA), "shear low": shear.min(), "shear high": shear.max()}


def bonded_pair(v1=(0.0, 0.0, 0.0), v2=(0.0, 0.0, 0.0), w1=(0.0, 0.0, 0.0), w2=(0.0, 0.0, 0.0), dx=0.0,
                pair: str = "pair_style zero 1e-3\npair_coeff * *\n") -> str:
    return ("units si\natom_style bpm/sphere\nnewton off off\ncomm_modify vel yes\n"
            "region box block -0.02 0.02 -0.02 0.02 -0.02 0.02\n"
            "create_box 1 box bond/types 1 extra/bond/per/atom 1 extra/special/per/atom 1\n"
            f"create_atoms 1 single 0 0 0 units box\ncreate_atoms 1 single {L0 + dx!r} 0 0 units box\n"
            "set type 1 diameter 0.00045\nset type 1 density 2500\n" + pair
            + "special_bonds lj/coul 1 1 1\nbond_style musen/elastic breakage none\n"
            f"bond_coeff 1 {E!r} {G!r} {D!r} {L0!r} 1e12 1e12\ncreate_bonds single/bond 1 1 2\n"
            f"set atom 1 vx {v1[0]!r} vy {v1[1]!r} vz {v1[2]!r}\nset atom 2 vx {v2[0]!r} vy {v2[1]!r} vz {v2[2]!r}\n"
            f"set atom 1 omega {w1[0]!r} {w1[1]!r} {w1[2]!r}\nset atom 2 omega {w2[0]!r} {w2[1]!r} {w2[2]!r}\n"
            f"timestep {DT!r}\nfix 1 all musen/nve\ncompute er all erotate/sphere\n"
            "variable total equal ke+c_er+ebond+evdwl\n")


def energy_history(tmp_path, deck: str, steps: int = 100_000, every: int = 1, energy: str = "total") -> np.ndarray:
    """Kinetic (translation and rotation) + bond (+ pair) energy [J], every ``every`` steps
    (or another of the deck's variables)."""
    out = tmp_path / "energy.txt"
    lmp = InProcess(tmp_path)(deck + f"variable bond equal ebond\n"
                              f"fix e all ave/time {every} 1 {every} v_{energy} file {out} format ' %.17g'\n"
                              f"run {steps}\n")
    lmp.close()
    return np.loadtxt(out)[:, 1]


MODES = {
    # name: initial condition, the frequency whose Verlet error it shows (None: several)
    "stretch": (dict(dx=1e-6), "stretch"),
    "twist": (dict(w1=(50.0, 0.0, 0.0), w2=(-50.0, 0.0, 0.0)), "twist"),
    "bend": (dict(w1=(0.0, 0.0, 50.0), w2=(0.0, 0.0, -50.0)), "bend"),
    "shear": (dict(v1=(0.0, -1e-3, 0.0), v2=(0.0, 1e-3, 0.0)), None),
    "all": (dict(dx=1e-6, v1=(-1e-4, -5e-4, -3e-4), v2=(1e-4, 5e-4, 3e-4), w1=(20.0, -10.0, 30.0),
                 w2=(-40.0, 15.0, 5.0)), None),
}


@pytest.mark.parametrize("mode", list(MODES))
def test_an_undamped_bonded_pair_keeps_its_energy_over_1e5_steps(tmp_path, mode):
    """Velocity Verlet on a harmonic mode of angular frequency w keeps a shadow energy: the
    energy itself oscillates with relative amplitude (w dt)^2 / 4 and does not drift. The
    bond's four springs are such modes while the bond does not turn: the measured amplitude
    is that of the mode's frequency (to 1 %: the stiffnesses are MUSEN's), never above that
    of the pair's highest frequency (measured: 1.0535e-5, 9.755e-7, 1.3006e-6 for stretch,
    twist and bend, the formula's to 4 digits), and no drift shows in 1e5 steps (the fitted
    trend is at most 2e-8 of the energy, what sampling an oscillation leaves; the bound
    asserted, 1e-7, is 1 % of the stretch's amplitude)."""
    initial, own = MODES[mode]
    energy = energy_history(tmp_path, bonded_pair(**initial))
    assert len(energy) == 100_001
    deviation = np.abs(energy / energy[0] - 1.0).max()
    w = pair_frequencies()
    bound = (max(w.values()) * DT) ** 2 / 4
    assert deviation <= 1.01 * bound
    if own:
        assert deviation == pytest.approx((w[own] * DT) ** 2 / 4, rel=0.01)
    trend = np.polyfit(np.arange(len(energy)), energy / energy[0], 1)[0] * len(energy)
    assert abs(trend) <= 1e-7


def test_a_resting_contact_pair_style_adds_nothing(tmp_path):
    """pair_style musen/hertz-mindlin with the bonded spheres apart (0.45 mm spheres 0.5 mm
    apart): its energy stays 0 and the pair's energy history is that of pair_style zero."""
    pair = "pair_style musen/hertz-mindlin\npair_coeff * * 3.138e10 6.925e9 0.9 0.45 0.05\n"
    initial = MODES["all"][0]
    with_contacts = energy_history(tmp_path / "hm", bonded_pair(**initial, pair=pair), steps=20_000, every=100)
    without = energy_history(tmp_path / "zero", bonded_pair(**initial), steps=20_000, every=100)
    assert np.array_equal(with_contacts, without)


def test_a_tumbling_pair_does_not_keep_its_vibration_energy(tmp_path):
    """MUSEN's bond is incremental, and its carried vectors (shear overlap, torsion and
    bending moments) are turned each step by M(t, Phi) with t = b_prev x b unnormalised:
    |t| is L0^2 times the bond's turn, 2.5e-7 of it for a 0.5 mm bond in SI units. So while
    the bond turns, the moments stay where they were in space: a torsion moment becomes a
    bending one (another stiffness) and the vibration energy is not kept. A pair tumbling
    at 2e4 1/s (3.2 turns in 1e5 steps) with a small twist: its energy beyond that of the
    tumbling alone changes by several per cent; without the tumbling it keeps to 1e-6."""
    spin = 2e4
    tumbling = dict(v1=(0.0, -spin * L0 / 2, 0.0), v2=(0.0, spin * L0 / 2, 0.0))
    alone = energy_history(tmp_path / "alone", bonded_pair(**tumbling, w1=(0.0, 0.0, spin), w2=(0.0, 0.0, spin)),
                           every=100)
    twisted = energy_history(tmp_path / "twisted", bonded_pair(**tumbling, w1=(50.0, 0.0, spin),
                                                               w2=(-50.0, 0.0, spin)), every=100)
    vibration = twisted - alone
    change = np.abs(vibration / vibration[0] - 1.0).max()
    assert change > 0.05
    still = energy_history(tmp_path / "still", bonded_pair(w1=(50.0, 0.0, 0.0), w2=(-50.0, 0.0, 0.0)), every=100)
    assert np.abs(still / still[0] - 1.0).max() < 1e-6


#: The same pair in LAMMPS's lj units: lengths in 0.5 mm, times in 1 us, masses in 1e-7 kg
#: (pressure unit 2e8 Pa, density unit 800 kg/m^3, energy unit 2.5e-2 J).
LENGTH, TIME, MASS_UNIT = 5e-4, 1e-6, 1e-7
PRESSURE, DENSITY, ENERGY = MASS_UNIT / (LENGTH * TIME**2), MASS_UNIT / LENGTH**3, MASS_UNIT * LENGTH**2 / TIME**2


def _in_lj(deck: str, spin: float, twist: float) -> str:
    v = spin * L0 / 2 * TIME / LENGTH
    w, t = spin * TIME, twist * TIME
    return ("units lj\natom_style bpm/sphere\nnewton on off\ncomm_modify vel yes\n"
            "region box block -40 40 -40 40 -40 40\n"
            "create_box 1 box bond/types 1 extra/bond/per/atom 1 extra/special/per/atom 1\n"
            "create_atoms 1 single 0 0 0 units box\ncreate_atoms 1 single 1.0 0 0 units box\n"
            f"set type 1 diameter {0.00045 / LENGTH!r}\nset type 1 density {2500 / DENSITY!r}\n"
            "pair_style zero 2.0\npair_coeff * *\nbond_style musen/elastic breakage none\n"
            f"bond_coeff 1 {E / PRESSURE!r} {G / PRESSURE!r} {D / LENGTH!r} 1.0 1e30 1e30\n"
            "create_bonds single/bond 1 1 2\n"
            f"set atom 1 vy {-v!r}\nset atom 2 vy {v!r}\nset atom 1 omega {t!r} 0 {w!r}\n"
            f"set atom 2 omega {-t!r} 0 {w!r}\ntimestep {DT / TIME!r}\nfix 1 all musen/nve\n"
            "compute er all erotate/sphere\nvariable total equal ke+c_er+ebond+evdwl\nthermo_modify norm no\n")


def test_the_bond_depends_on_the_unit_of_length_only_where_it_turns(tmp_path):
    """The same pair in SI and in lj units (L0 = 1), its bond energy: the same history where
    the bond does not turn (the model is a set of linear springs, invariant under a change
    of units), another once it tumbles (|t| = L0^2 times the turn: 2.5e-7 of it in SI, all
    of it in lj units, so there the carried vectors turn with the bond)."""
    histories = {}
    for name, spin in (("still", 0.0), ("tumbling", 2e4)):
        si = bonded_pair(v1=(0.0, -spin * L0 / 2, 0.0), v2=(0.0, spin * L0 / 2, 0.0), w1=(50.0, 0.0, spin),
                         w2=(-50.0, 0.0, spin))
        histories[name] = [energy_history(tmp_path / f"{name}-{units}", deck, steps=20_000, every=100, energy="bond")
                           * scale for units, deck, scale in (("si", si, 1.0), ("lj", _in_lj(si, spin, 50.0), ENERGY))]
    si, lj = histories["still"]
    assert np.abs(lj - si).max() < 1e-9 * si.max()
    si, lj = histories["tumbling"]
    assert np.abs(lj - si).max() > 0.02 * si.max()  # 5.5 % within 0.64 turns


# ------------------------------------------------------------ a broken bond and its contacts
def test_a_broken_bond_stays_in_the_special_list(tmp_path):
    """LAMMPS's BPM decks exclude bonded pairs from the pair style (special_bonds lj 0 1 1)
    and bpm/rotational takes a broken bond out of the special list. musen/elastic does
    not: the two spheres of a broken bond keep a weight of 0 and pass through each other,
    until `delete_bonds all stats remove special` rebuilds the list (the other bonds keep
    their state through it)."""
    deck = ("units lj\natom_style bpm/sphere\nspecial_bonds lj 0.0 1.0 1.0 coul 1.0 1.0 1.0\nnewton on off\n"
            "comm_modify vel yes cutoff 2.6\nregion box block -10 10 -10 10 -10 10\n"
            "create_box 1 box bond/types 2 extra/bond/per/atom 4 extra/special/per/atom 10\n"
            "create_atoms 1 single 0 0 0 units box\ncreate_atoms 1 single 1.1 0 0 units box\n"
            "create_atoms 1 single 0 1.1 0 units box\n"
            "pair_style gran/hooke/history 1.0 NULL 0.5 NULL 0.1 1\npair_coeff 1 1\n"
            "bond_style musen/elastic breakage standard\n"
            "bond_coeff 1 5.7 2.2 0.5 NULL 0.05 1e9\nbond_coeff 2 5.7 2.2 0.5 NULL 1e9 1e9\n"
            "create_bonds single/bond 1 1 2\ncreate_bonds single/bond 2 1 3\n"
            "compute nb all nbond/atom\ncompute bonds all reduce sum c_nb\n"
            "compute bl all bond/local engpot\ncompute e all reduce sum c_bl inputs local\n"
            "thermo_style custom step c_bonds c_e\nthermo_modify norm no\ntimestep 0.01\nfix 1 all nve/bpm/sphere\n"
            "group two id 2\ngroup three id 3\nvelocity three set 0.0 0.0 0.02\nvelocity two set 0.5 0 0\nrun 100\n")
    closest = {}
    for fix in ("", "delete_bonds all stats remove special\n"):
        lmp = InProcess(tmp_path / str(bool(fix)))(deck)
        assert lmp.scalar("bonds") == 2.0  # 1-2 broke (pulled apart), 1-3 holds (both ends count)
        loaded = lmp.scalar("e")
        assert loaded > 0.0
        lmp(fix + "velocity two set -1.0 0 0\nrun 0\n")
        assert lmp.scalar("e") == loaded  # bond 1-3 kept its state
        nearest = math.inf
        for _ in range(60):
            lmp("run 5 post no\n")
            x = lmp.atoms("x")
            nearest = min(nearest, float(np.linalg.norm(x[0] - x[1])))
        closest[bool(fix)] = nearest
        lmp.close()
    assert closest[False] < 0.1  # no contact: sphere 2 went through sphere 1 (diameters 1)
    assert closest[True] > 0.5  # the granular contact stopped it


# --------------------------------------------------------- the pair style, where it applies
def test_the_contact_data_file_keeps_the_coefficients_and_says_what_it_loses(tmp_path):
    deck = ("units si\natom_style bpm/sphere\nnewton off off\ncomm_modify vel yes\n"
            "region box block -0.01 0.01 -0.01 0.01 -0.01 0.01\ncreate_box 2 box\n"
            "create_atoms 1 single 0 0 0 units box\ncreate_atoms 2 single 0.00049 0 0 units box\n"
            "set type * diameter 0.0005\nset type * density 2500\npair_style musen/hertz-mindlin\n"
            "pair_coeff 1 1 3.1e10 6.9e9 0.9 0.45 0.05\npair_coeff 2 2 2.1e10 5.9e9 0.8 0.35 0.04\n"
            "pair_coeff 1 2 2.6e10 6.4e9 0.85 0.4 0.045\nrun 0\n")
    lmp = InProcess(tmp_path, "log.write")(deck + f"write_data {tmp_path / 'c.data'} pair ij\n")
    force = lmp.atoms("f")
    log = lmp.close()
    assert "write_data keeps the musen/hertz-mindlin coefficients but not the contacts' tangential" in log
    text = (tmp_path / "c.data").read_text()
    rows = text.split("PairIJ Coeffs # musen/hertz-mindlin")[1].strip().splitlines()[:3]
    assert [[float(v) for v in row.split()] for row in rows] == [
        [1, 1, 3.1e10, 6.9e9, 0.9, 0.45, 0.05], [1, 2, 2.6e10, 6.4e9, 0.85, 0.4, 0.045],
        [2, 2, 2.1e10, 5.9e9, 0.8, 0.35, 0.04]]
    again = InProcess(tmp_path, "log.read")("units si\natom_style bpm/sphere\nnewton off off\ncomm_modify vel yes\n"
                                            f"pair_style musen/hertz-mindlin\nread_data {tmp_path / 'c.data'}\n"
                                            "run 0\n")
    assert np.array_equal(again.atoms("f"), force) and abs(force[0, 0]) > 0.0
    again.close()


def test_an_elastic_head_on_contact_keeps_its_energy(tmp_path):
    """e = 1: no damping, and head on no tangential spring: the Hertz normal force is
    conservative, kinetic + elastic energy keep to velocity Verlet's error (the
    contact's stiffness grows with the overlap; the bound is (w dt)^2 / 4 at the deepest
    overlap, w^2 = 1.5 Kn / m*) and the spheres part at the speed they met."""
    v = 0.5
    deck = ("units si\natom_style bpm/sphere\nnewton off off\ncomm_modify vel yes\n"
            "region box block -0.01 0.01 -0.01 0.01 -0.01 0.01\ncreate_box 1 box\n"
            "create_atoms 1 single 0 0 0 units box\ncreate_atoms 1 single 0.00051 0 0 units box\n"
            "set type 1 diameter 0.0005\nset type 1 density 2500\npair_style musen/hertz-mindlin\n"
            f"pair_coeff 1 1 3.1e10 6.9e9 1.0 0.45 0.0\nset atom 1 vx {v / 2!r}\nset atom 2 vx {-v / 2!r}\n"
            "timestep 1e-9\nfix 1 all musen/nve\ncompute er all erotate/sphere\n"
            "variable total equal ke+c_er+evdwl\n")
    energy = energy_history(tmp_path, deck, steps=10_000, every=1)
    assert energy[0] > 0.0
    mass = 2500 * math.pi / 6 * 0.0005**3
    reduced, radius = mass / 2, 0.000125
    estar = 3.1e10
    # deepest overlap: (15/16 m* v^2 / (E* sqrt(R*)))^(2/5)
    delta = (15 / 16 * reduced * v**2 / (estar * math.sqrt(radius))) ** 0.4
    w = math.sqrt(1.5 * 2 * estar * math.sqrt(radius * delta) / reduced)
    assert np.abs(energy / energy[0] - 1.0).max() <= (w * 1e-9) ** 2 / 4
    lmp_energy = energy[-1]
    assert lmp_energy == pytest.approx(energy[0], rel=1e-9)  # parted: all kinetic again


@pytest.mark.parametrize("special, touches", [("lj/coul 1 1 1", True), ("lj 0.0 1.0 1.0 coul 1.0 1.0 1.0", True),
                                              ("lj/coul 0 1 1", False)])
def test_the_contact_of_bonded_spheres_ignores_special_weights(tmp_path, special, touches):
    """musen/hertz-mindlin computes every pair its neighbour list holds at full strength
    (MUSEN's contacts do not know bonds); LAMMPS leaves a bonded pair out of the list only
    where both its lj and coul weights are 0. (LAMMPS's granular styles skip lj weight 0.)"""
    lmp = InProcess(tmp_path)("units si\natom_style bpm/sphere\nnewton off off\ncomm_modify vel yes\n"
                              f"special_bonds {special}\nregion box block -0.01 0.01 -0.01 0.01 -0.01 0.01\n"
                              "create_box 1 box bond/types 1 extra/bond/per/atom 1 extra/special/per/atom 1\n"
                              "create_atoms 1 single 0 0 0 units box\ncreate_atoms 1 single 0.00049 0 0 units box\n"
                              "set type 1 diameter 0.0005\nset type 1 density 2500\npair_style musen/hertz-mindlin\n"
                              "pair_coeff * * 3.1e10 6.9e9 0.9 0.45 0.05\nbond_style musen/elastic\n"
                              f"bond_coeff 1 {E!r} {G!r} {D!r} NULL 1e12 1e12\ncreate_bonds single/bond 1 1 2\nrun 0\n")
    # 10 um overlap of 0.5 mm glass spheres: Hertz's (4/3) E* sqrt(R*) delta^1.5 = 14.6 N
    hertz = 4 / 3 * 3.1e10 * math.sqrt(0.000125) * 1e-5**1.5
    assert lmp.atoms("f")[0, 0] == (pytest.approx(-hertz, rel=1e-9) if touches else 0.0)
    lmp.close()


def test_musen_nve_refuses_the_bond_that_reads_orientations(tmp_path):
    lmp = InProcess(tmp_path)("units si\natom_style bpm/sphere\nnewton on off\ncomm_modify vel yes\n"
                              "region box block -0.01 0.01 -0.01 0.01 -0.01 0.01\n"
                              "create_box 1 box bond/types 1 extra/bond/per/atom 1 extra/special/per/atom 1\n"
                              "create_atoms 1 single 0 0 0 units box\ncreate_atoms 1 single 0.0005 0 0 units box\n"
                              "set type 1 diameter 0.0005\nset type 1 density 2500\npair_style zero 1e-3\n"
                              "pair_coeff * *\nspecial_bonds lj 0.0 1.0 1.0 coul 1.0 1.0 1.0\nbond_style bpm/rotational\n"
                              "bond_coeff 1 1e3 1e3 1e-6 1e-6 1 1 1 1 0 0 0 0\ncreate_bonds single/bond 1 1 2\n"
                              "fix 1 all musen/nve\n")
    with pytest.raises(Exception, match="does not integrate the orientations that bond_style bpm/rotational reads"):
        lmp("run 1\n")
    lmp.close()
