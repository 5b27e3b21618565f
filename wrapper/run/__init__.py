"""Stage 3 of the pipeline: running a test in a DEM engine; the run folder.

``compress``   one compression in the engine the settings name (``compression.engine``)
``impact``     one impact on a fixed target (LAMMPS)
``engine``     the one interface every engine and test go through (write, execute, read)
``folder``     the run folder every engine leaves: ``run.json``, building it, reading it
``datafile``   ``agglomerate.data``, the spheres and bonds in the test's frame
``outputs``    the raw records of a deck -> ``force.csv`` / ``impact.csv`` / ``broken_bonds.csv``
``templating`` the Jinja environment of every engine's input (numbers only)
``lammps/``    the LAMMPS engine: deck, driver (progress, stop rules, errors), MPI worker,
               the compiled MUSEN models (``plugin/``, ``plugin_build``)
``musen/``     the MUSEN engine: scene and job script, CMUSEN, its outputs
"""

from wrapper.run.compress import compress
from wrapper.run.impact import impact
from wrapper.run.lammps.driver import LammpsError

__all__ = ["LammpsError", "compress", "impact"]
