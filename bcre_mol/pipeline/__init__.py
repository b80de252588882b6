"""From a config to a result: the problem of each variant (:mod:`.problem`, :mod:`.surface`,
:mod:`.mixture`), what a run needs before it starts (:mod:`.resources`), signals and
checkpoints (:mod:`.control`), and the one function that runs a config (:mod:`.runner`).
"""
