"""Stage 6 of the pipeline: campaigns of thousands of compressions.

``study``   the study definition (TOML), its parameter sweep, seeds and run identities
``shipped`` the studies shipped with the package, by name
``task``    one task in a fresh process: generate an agglomerate, or compress and analyse
``launcher`` a warm process that forks a fresh child per task (the local pool)
``runner``  the coordinator: local process pool or Dask, resumable, progress, counts
``store``   the study folder on disk: results, per-item locks, leftovers of killed tasks
``table``   the study table (results.csv, results.parquet)
``report``  the figures and tables of a study and its REPORT.md
"""
