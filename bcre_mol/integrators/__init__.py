"""The time integrators. They know no model: a right-hand side, its Jacobian or a
preconditioner, the sparsity, the state's constraints, output times and tolerances in, an
:class:`~.cvode.IntegrationResult` out.  :mod:`.cvode` drives SUNDIALS CVODE through
scikit-sundae.
"""
