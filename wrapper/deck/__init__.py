"""Stage 2 of the pipeline: the tests as a model, whatever engine runs them.

``settings``  materials, contacts, bonds, platens, loading (validated, SI units)
``profiles``  named sets of settings (default: MUSEN's models compiled into LAMMPS), and
              settings tables merged on top of one
``records``   records of earlier code read as they ran; what a run's id is made of
``physics``   beam mapping of the bonds, damping, time-step limits, Hertz, rotation
``geometry``  where and when a test happens: platens or target, time step, run length

Each engine writes its own input from these (``wrapper.run.lammps.deck``,
``wrapper.run.musen.scene``).
"""

from wrapper.deck.settings import SimulationSettings

__all__ = ["SimulationSettings"]
