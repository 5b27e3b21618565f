"""The LAMMPS engine: write the deck, execute it through the ``lammps`` module, read its files.

``deck``          the Jinja template -> ``in.compress`` and ``agglomerate.data`` (write)
``driver``        runs a deck in chunks: progress, early stop, LAMMPS errors (execute)
``worker``        the same driver on each MPI rank (``--ranks N``)
``loader``        imports the wheel's module with MPICH loaded (the libmpi fix)
``plugin/``       C++ sources of MUSEN's bond and rolling models (the default), and
``plugin_build``  their build at first use into a cache
``compress``      one compression: agglomerate folder -> run folder (reading the deck's
                  files through ``wrapper.run.outputs``)
``impact``        one impact on a fixed target: deck, driver with the deck's stop rule,
                  outputs
"""
