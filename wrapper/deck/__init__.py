"""Stage 2 of the pipeline: LAMMPS decks for the uniaxial compression.

``settings``  materials, contacts, bonds, platens, loading (validated, SI units)
``physics``   beam mapping of the bonds, damping, time-step limits, rotation
``render``    the Jinja template -> ``in.compress`` and the data file ``agglomerate.data``
"""

from wrapper.deck.render import Deck, render_deck
from wrapper.deck.settings import SimulationSettings

__all__ = ["Deck", "SimulationSettings", "render_deck"]
