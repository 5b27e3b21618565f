"""Stage 4 of the pipeline: what a compression did to the agglomerate.

``fragments``  fragments of the intact bond network and the paper's breakage criterion
"""
