"""The time integrators. They know no model: a right-hand side, its Jacobian or a
preconditioner, the sparsity, the state's constraints, output times and tolerances in, an
:class:`~.base.IntegrationResult` out.  :mod:`.base` holds what they share (the inputs'
protocol, the result, the outputs); :mod:`.cvode` drives SUNDIALS CVODE (BDF, Adams)
through scikit-sundae; :mod:`.arkode` drives SUNDIALS ARKODE (explicit Runge-Kutta, SSP)
through sundials4py, on the Pythons that have it (>= 3.12).
"""
