"""Stage 3 of the pipeline: running a compression in a DEM engine; the run folder.

``compress``  one compression in the engine the settings name (``compression.engine``)
``impact``    one impact on a fixed target (LAMMPS)
``folder``    the run folder every engine leaves: ``run.json``, the file names, records
``outputs``   the raw force and broken-bond files -> ``force.csv`` / ``broken_bonds.csv``
``lammps/``   the LAMMPS engine: deck, driver (progress, early stop, errors), MPI worker,
              the compiled MUSEN models (``plugin/``, ``plugin_build``)
``musen/``    the MUSEN engine: scene and job script, CMUSEN, its outputs
"""

from wrapper.run.compress import compress
from wrapper.run.impact import impact
from wrapper.run.lammps.driver import LammpsError

__all__ = ["LammpsError", "compress", "impact"]
