"""Stage 4 of the pipeline: what a compression did to the agglomerate.

``fragments``     fragments of the intact bond network and the paper's breakage criterion
``breakage``      breakage deformation, force and energy of one run
``run_analysis``  ``coreshell analyze``: breakage.json and force.png of a run folder
"""
