"""An independent reference DEM integrator for the coreshell compression decks.

Pure Python/NumPy, readable first and vectorised second; it imports nothing from
``wrapper``. It implements the same equations as the LAMMPS decks (``docs/model.md``):
Hertz-Mindlin contacts with restitution damping, rolling and twisting resistance; the
``bpm/rotational`` bond with its breakage rule or MUSEN's; a spin drag; a fixed and a
moving plane platen; velocity Verlet with Richardson quaternion integration.

    from reference import Simulation, contact_models, bond_coefficients, read_agglomerate
"""

from reference.bond import BondCoefficients, bond_forces, breaks
from reference.contact import ContactModel, contact_forces
from reference.files import read_agglomerate, rotation_to_z
from reference.materials import bond_coefficients, breakage_rule, contact_models, spin_drag
from reference.simulation import Record, Simulation

__all__ = [
    "BondCoefficients",
    "ContactModel",
    "Record",
    "Simulation",
    "bond_coefficients",
    "bond_forces",
    "breakage_rule",
    "breaks",
    "contact_forces",
    "contact_models",
    "read_agglomerate",
    "rotation_to_z",
    "spin_drag",
]
