"""The configuration: the typed schema of every section and key (:mod:`.schema`), the
safe expressions of the initial state, sources and tables (:mod:`.expressions`), and the
generated reference of the keys (:mod:`.docs`).
"""
