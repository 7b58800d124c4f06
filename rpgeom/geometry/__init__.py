"""Riemann–Poisson geometry: Poisson structures, metrics on 1-forms, the contravariant
Levi-Civita connection, its curvature, and the 4-brackets built from it.

Imports only :mod:`rpgeom.core` and :mod:`rpgeom.algebras`.
"""
