"""MUSEN's rolling resistance, applied by the driver between runs of a few steps.

MUSEN (``ModelPPHertzMindlin``, ``ModelPWHertzMindlin``) gives each sphere, at every
contact, a torque ``mu_r |F_n| r`` against its own angular velocity, without a spring.
LAMMPS's ``rolling sds`` resists the relative rolling of two spheres instead, so a
fragment turning as a whole feels it only at the platens, and no LAMMPS command adds a
torque that depends on a sphere's contacts. At the paper's values MUSEN's torque changes a
loaded sphere's spin by ``mu_r r sum|F_n| dt / I`` ~ 1e3 rad/s in one step, more than any
spin it meets: MUSEN's loaded spheres, and its fragments, barely turn.

After every run of K steps the driver takes from each sphere the spin that this torque
would take away in K steps, ``mu_r r_i L_i K dt / I_i``, and never more than the sphere
has (the torque opposes the spin; it does not reverse it). ``L_i`` is the sum of the
normal forces of its contacts: the platen contacts' from the wall fixes, the sphere
contacts' from the trace of the per-atom virial of the pair forces (``compute
stress/atom NULL pair``, averaged by the deck's ``fix contactload`` at the check steps),
``-tr(s_i) = (1/2) sum_j d_ij |F_n,ij|`` with the centre distance ``d_ij`` taken as
``2 r_i``: exact for equal spheres, 1.5x too high for a small sphere on a large one and
0.75x for a large on a small. SI units.
"""

from __future__ import annotations

import time

import numpy as np

#: The deck's per-atom fix holding the diagonal of the pair virial at the check steps.
LOAD_FIX = "contactload"
#: The platen fixes (per-atom arrays: flag, force on the sphere x y z, ...).
PLATEN_FIXES = ("top", "bottom")


def _gather(lmp, name: str, count: int) -> np.ndarray:
    return np.ctypeslib.as_array(lmp.gather(name, 1, count)).reshape(-1, count)


class MusenRolling:
    """Apply MUSEN's rolling torque every ``every`` steps (see the module docstring)."""

    def __init__(self, lmp, friction: float, every: int, timestep: float) -> None:
        radius = np.ctypeslib.as_array(lmp.gather_atoms("radius", 1, 1)).astype(float)
        mass = np.ctypeslib.as_array(lmp.gather_atoms("rmass", 1, 1)).astype(float)
        self.radius = radius
        # Spin [rad/s] taken in `every` steps per newton of contact load.
        self.kick = friction * radius * every * timestep / (0.4 * mass * radius**2)
        self.seconds = 0.0

    def contact_load(self, lmp) -> np.ndarray:
        """Sum of the contact normal forces on each sphere [N]."""
        trace = _gather(lmp, f"f_{LOAD_FIX}", 3).sum(axis=1)
        load = np.maximum(-trace, 0.0) / self.radius
        for name in PLATEN_FIXES:
            load = load + np.abs(_gather(lmp, f"f_{name}", 8)[:, 3])
        return load

    def check(self, lmp) -> None:
        t0 = time.perf_counter()
        omega = np.ctypeslib.as_array(lmp.gather_atoms("omega", 1, 3)).reshape(-1, 3).astype(float)
        spin = np.linalg.norm(omega, axis=1)
        taken = np.minimum(spin, self.kick * self.contact_load(lmp))
        scale = np.divide(spin - taken, spin, out=np.zeros_like(spin), where=spin > 0)
        omega *= scale[:, None]
        lmp.scatter_atoms("omega", 1, 3, np.ctypeslib.as_ctypes(omega.ravel()))
        self.seconds += time.perf_counter() - t0
