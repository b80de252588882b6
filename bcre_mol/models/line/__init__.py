"""One axis, one species: the paper's equations on a line (:mod:`.system`) and their compiled
cell loops (:mod:`.kernels`).
"""
