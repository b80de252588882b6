"""Results as files: the Dataset of a run (:mod:`.dataset`, :mod:`.surface` for two axes),
its atomic netCDF4 writer and the reader of a restart.
"""
