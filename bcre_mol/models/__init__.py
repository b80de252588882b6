"""The semi-discrete systems, one subpackage per variant: each holds its system (the state
layout, the right-hand side, the Jacobian) and its compiled cell loops.

``line``     one axis, one species (the paper's equations)
``surface``  two axes, one species (a pile on a table)
``mixture``  one axis, two species (segregation)
"""
