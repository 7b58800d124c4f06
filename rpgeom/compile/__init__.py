"""From CasADi graphs to machine code: the sympy -> SX bridge, the one compile-and-cache
pipeline and the C export. Knows nothing of systems: it takes CasADi functions.
"""
