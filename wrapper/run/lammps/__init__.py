"""The LAMMPS engine: write the deck, execute it through the ``lammps`` module, read its files.

``deck``          the Jinja templates -> the deck's parts and ``agglomerate.data`` (write)
``driver``        runs a deck's parts in chunks: progress, stop rules, LAMMPS errors (execute)
``worker``        the same driver on each MPI rank (``--ranks N``)
``engine``        both tests behind ``wrapper.run.engine``'s interface: render, write the
                  deck and ``plan.json``, execute, read (``wrapper.run.outputs``)
``loader``        imports the wheel's module with MPICH loaded (the libmpi fix)
``plugin/``       C++ sources of MUSEN's bond and rolling models (the default), and
``plugin_build``  their build at first use into a cache
"""
