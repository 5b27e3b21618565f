"""An independent reference DEM integrator for the coreshell compression decks.

Pure Python/NumPy, readable first and vectorised second; it imports nothing from
``wrapper``. It implements the same equations as the LAMMPS decks (``docs/model.md``):
Hertz-Mindlin contacts with restitution damping, rolling and twisting resistance; the
``bpm/rotational`` bond with its breakage rule or MUSEN's; a spin drag; a fixed and a
moving plane platen; velocity Verlet with Richardson quaternion integration.

Optionally MUSEN's own models instead, written from MUSEN's ``ModelSBElastic`` and
Hertz-Mindlin equations: its elastic solid bond (``reference.musen_bond``;
``Simulation(..., bond_model="musen")`` with ``musen_bond_coefficients``) and its rolling
resistance ``-mu_r |F_n| r omega/|omega|`` (``Simulation(..., rolling="musen",
rolling_friction=mu_r)``, with the contact models' own rolling resistance off) and its
Hertz-Mindlin contact law itself, particle-particle and particle-wall, with its rolling
resistance and an energy account (``reference.musen_contact``;
``Simulation(..., contact="musen")`` with :class:`MusenInteraction` for the pairs and the
platens, e.g. from ``musen_interactions(settings)``).

    from reference import Simulation, contact_models, bond_coefficients, read_agglomerate
"""

from reference.bond import BondCoefficients, bond_forces, breaks
from reference.contact import ContactModel, contact_forces, hertz_elastic_force, musen_rolling_torque
from reference.files import read_agglomerate, rotation_to_z
from reference.materials import (bond_coefficients, breakage_rule, contact_models, musen_bond_coefficients,
                                 musen_interactions, rolling_friction, rolling_model, spin_drag)
from reference.musen_bond import (MusenBondCoefficients, MusenBondResult, MusenBondState, musen_bond_energy,
                                  musen_bond_forces)
from reference.musen_contact import (MusenContactResult, MusenDissipation, MusenInteraction, musen_plane_contacts,
                                     musen_pp_forces, musen_pp_geometry, musen_pw_forces)
from reference.simulation import Record, Simulation

__all__ = [
    "BondCoefficients",
    "ContactModel",
    "MusenBondCoefficients",
    "MusenBondResult",
    "MusenBondState",
    "MusenContactResult",
    "MusenDissipation",
    "MusenInteraction",
    "Record",
    "Simulation",
    "bond_coefficients",
    "bond_forces",
    "breakage_rule",
    "breaks",
    "contact_forces",
    "contact_models",
    "hertz_elastic_force",
    "musen_bond_coefficients",
    "musen_bond_energy",
    "musen_bond_forces",
    "musen_interactions",
    "musen_plane_contacts",
    "musen_pp_forces",
    "musen_pp_geometry",
    "musen_pw_forces",
    "musen_rolling_torque",
    "read_agglomerate",
    "rolling_friction",
    "rolling_model",
    "rotation_to_z",
    "spin_drag",
]
