"""The compiled bond's energy (issue 32, part 2): ebond (thermo), compute bond/local (its
engpot, force and single()'s extra values b1-b7) against the analytic energy of MUSEN's four linear springs.

One bond between two glass spheres, the atoms held still (no integrator) with a velocity or
spin of their own: each force evaluation advances the bond's state by exactly one step of
that motion, so after N steps the tangential overlap is N dt v, the torsion moment
2 G I / L0 N dt w, the bending moment E I / L0 N dt w; the stored energy of each spring is
load^2 / (2 k). The normal spring holds 0.5 E A (r - L0)^2 / L0 from the start.
"""

from __future__ import annotations

import math
import shutil
import subprocess

import pytest

from wrapper.run.lammps import plugin_build
from wrapper.run.lammps.loader import lmp_executable

E, G, D, L0 = 4e8, 1.5e8, 2e-4, 5e-4
A, I = math.pi * D**2 / 4, math.pi * D**4 / 64
DT, N = 1e-8, 50


def run_bond(tmp_path, *, dx=0.0, velocity=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0), steps=N) -> dict[str, float]:
    """Energies [J] and single()'s values after ``steps`` evaluations of one bond along x."""
    x2 = L0 + dx
    (tmp_path / "two.data").write_text(
        "pair\n\n2 atoms\n1 bonds\n1 atom types\n1 bond types\n\n-0.01 0.01 xlo xhi\n-0.01 0.01 ylo yhi\n"
        "-0.01 0.01 zlo zhi\n\nAtoms # bpm/sphere\n\n1 1 1 0.0005 2500 0 0 0\n"
        f"2 1 1 0.0005 2500 {x2!r} 0 0\n\nVelocities\n\n1 0 0 0 0 0 0\n"
        f"2 {velocity[0]!r} {velocity[1]!r} {velocity[2]!r} {omega[0]!r} {omega[1]!r} {omega[2]!r}\n\n"
        "Bonds\n\n1 1 1 2\n")
    shutil.copy(plugin_build.plugin_library(), tmp_path / plugin_build.PLUGIN_NAME)
    (tmp_path / "in.test").write_text(
        "plugin load ./musen_plugin.so\nunits si\natom_style bpm/sphere\nnewton on off\ncomm_modify vel yes\n"
        "read_data two.data\nbond_style musen/elastic\n"
        f"bond_coeff 1 {E!r} {G!r} {D!r} {L0!r} 1e12 1e12\npair_style zero 1e-3\npair_coeff * *\n"
        f"timestep {DT!r}\n"
        "compute bl all bond/local engpot force b1 b2 b3 b4 b5 b6 b7\ncompute sum all reduce sum c_bl[*] inputs local\n"
        "thermo_style custom step ebond c_sum[*]\nthermo_modify format float %.17g\n"
        f"thermo {steps}\nrun {steps}\n")
    out = subprocess.run([lmp_executable(), "-in", "in.test", "-log", "none"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr
    lines = out.stdout.splitlines()
    head = next(k for k, line in enumerate(lines) if line.split()[:2] == ["Step", "E_bond"])
    names = lines[head].split()
    values = [float(v) for v in lines[head + 2].split()]  # the row after `steps` steps
    row = dict(zip(names, values))
    keys = ["engpot", "force", "fn", "ft", "mn", "mt", "e_t", "e_tw", "e_b"]
    return {"ebond": row["E_bond"],
            **{k: row[f"c_sum[{i + 1}]"] for i, k in enumerate(keys)}}


def test_a_pulled_bond_stores_the_normal_spring_energy(tmp_path):
    dx = 1e-7
    e = run_bond(tmp_path, dx=dx)
    expected = 0.5 * E * A / L0 * dx**2
    for key in ("ebond", "engpot"):
        assert e[key] == pytest.approx(expected, rel=1e-9), key
    assert e["fn"] == pytest.approx(E * A * dx / L0, rel=1e-9)  # tension positive
    assert e["force"] == pytest.approx(-E * A * dx / L0, rel=1e-9)  # LAMMPS's sign: repulsion positive
    assert e["e_t"] == e["e_tw"] == e["e_b"] == 0.0


def _steps(e_measured: float, stiffness: float, rate: float) -> float:
    """How many steps of ``rate`` the measured energy of a spring of ``stiffness`` holds."""
    return math.sqrt(2.0 * e_measured / stiffness) / (rate * DT)


def test_a_sheared_bond_stores_the_tangential_spring_energy(tmp_path):
    v = 1e-3  # m/s, across the bond: u_t = steps dt v
    e = run_bond(tmp_path, velocity=(0.0, v, 0.0))
    kt = G * A / L0
    assert _steps(e["e_t"], kt, v) == pytest.approx(N, rel=1e-9)  # every step of the run advanced it
    expected = 0.5 * kt * (N * DT * v) ** 2
    assert e["ebond"] == pytest.approx(expected, rel=1e-9) and e["engpot"] == pytest.approx(expected, rel=1e-9)
    assert e["ft"] == pytest.approx(kt * N * DT * v, rel=1e-9)
    assert e["e_tw"] == e["e_b"] == 0.0


def test_a_twisted_bond_stores_the_torsion_spring_energy(tmp_path):
    w = 2.0  # rad/s about the bond's axis
    e = run_bond(tmp_path, omega=(w, 0.0, 0.0))
    k = 2.0 * G * I / L0
    expected = 0.5 * k * (N * DT * w) ** 2
    assert e["e_tw"] == pytest.approx(expected, rel=1e-9)
    assert e["mn"] == pytest.approx(k * N * DT * w, rel=1e-9)
    assert e["ebond"] == pytest.approx(expected, rel=1e-9) and e["e_t"] == e["e_b"] == 0.0


def test_a_bent_bond_stores_the_bending_and_the_shear_it_brings(tmp_path):
    w = 2.0  # rad/s across the bond: bending, and the contact point moves at w L0 / 2
    e = run_bond(tmp_path, omega=(0.0, 0.0, w))
    kb = E * I / L0
    assert e["e_b"] == pytest.approx(0.5 * kb * (N * DT * w) ** 2, rel=1e-9)
    kt = G * A / L0
    assert e["e_t"] == pytest.approx(0.5 * kt * (N * DT * w * L0 / 2) ** 2, rel=1e-9)
    assert e["ebond"] == pytest.approx(e["e_b"] + e["e_t"], rel=1e-12)
    assert e["engpot"] == pytest.approx(e["ebond"], rel=1e-12)
