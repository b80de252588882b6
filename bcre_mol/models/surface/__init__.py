"""Two axes, one species: a pile on a table of any shape (:mod:`.system`) and its compiled
cell loops (:mod:`.kernels`).
"""
