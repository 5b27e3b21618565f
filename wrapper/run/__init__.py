"""Stage 3 of the pipeline: running decks through the ``lammps`` Python module.

``lammps_loader``  imports the wheel's module with MPICH loaded (the libmpi fix)
``driver``         runs a deck in chunks: progress bar, early stop, LAMMPS errors
``worker``         the same driver on each MPI rank (``--ranks N``)
``outputs``        force.txt / broken_bonds.txt -> force.csv / broken_bonds.csv
``compress``       one compression: agglomerate folder -> run folder
``musen_outputs``  CMUSEN's monitors and bond export -> a run folder (``import-musen``)
``musen``          one compression in MUSEN: export, run CMUSEN, import
"""

from wrapper.run.compress import compress
from wrapper.run.driver import LammpsError

__all__ = ["LammpsError", "compress"]
