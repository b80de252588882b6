"""One axis, two species: the mixture of Boutreux and de Gennes with the capture exchange
(:mod:`.system`) and its compiled cell loops (:mod:`.kernels`).
"""
