"""The constitutive laws of the paper as pure compiled functions: the exchange laws
(:mod:`.exchange`, :mod:`.capture` for mixtures), the velocity profiles (:mod:`.velocity`),
the rolling equation (:mod:`.rolling`) and the physical parameters (:mod:`.parameters`).
"""
