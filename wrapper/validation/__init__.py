"""Validation of the LAMMPS decks against the independent reference integrator.

``harness``  runs a small case in LAMMPS (the project's deck and driver) and in ``reference/``
``cases``    the six cases of docs/validation.md, as rows of a table
``report``   ``coreshell validate``: the table on the terminal and as Markdown with plots
"""
