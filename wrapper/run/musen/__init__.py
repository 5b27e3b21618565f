"""The MUSEN engine: write MUSEN's scene and job script, execute CMUSEN, read its outputs.

``scene``    the scene (spheres, bonds, platens, materials) and job script (write)
``cmusen``   runs CMUSEN in that folder (execute; ``run_musen``)
``outputs``  CMUSEN's monitors and bond export -> a run folder (read; ``import-musen``)
``engine``   the compression behind ``wrapper.run.engine``'s interface
"""
