"""Lie algebras: the exact structure-constant table (:class:`LieAlgebra`), its
constructions, the matrix families (:class:`MatrixRepresentation`, :func:`representation`)
and the registry of built-in algebras.

``rpgeom.algebras.get(name, **params)`` builds one, ``names()`` lists them,
``register(name, factory)`` adds one.
"""

from rpgeom.algebras.catalogue import REGISTRY, entries, get, names, parse_spec, register
from rpgeom.algebras.lie_algebra import LieAlgebra, LieAlgebraError
from rpgeom.algebras.matrix_family import MatrixRepresentation, representation

__all__ = ["get", "names", "register", "entries", "REGISTRY", "parse_spec", "LieAlgebra",
           "LieAlgebraError", "MatrixRepresentation", "representation"]
