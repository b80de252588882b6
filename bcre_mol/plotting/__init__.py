"""Pictures of a result: profiles, comparisons and animations (:mod:`.figures`), the maps of a
surface (:mod:`.surface`) and a mixture's deposit as layers (:mod:`.stratigraphy`).
"""
