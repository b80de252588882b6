"""The validation of bcre-mol (installed as :mod:`bcre_mol.validation`): the
operator-splitting reference of the paper's appendix, manufactured solutions, grid and
tolerance convergence, the cross-check of the splitting against the method of lines and
the quick report (``bcre-mol validate``, ``bcre-mol crosscheck``). No layer of the model
imports it: it plugs into the command line.
"""
