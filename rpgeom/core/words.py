"""Enumerations of words: members that equal, print and serialise as their word.

The status of a run (:class:`rpgeom.dynamics.status.Status`) and the admissibility verdict
(:class:`rpgeom.core.verdict.Verdict`) are such enumerations, so JSON files, CSV columns and
the command line show plain words while the code compares against one set of members.
"""

from __future__ import annotations

from enum import Enum

__all__ = ["Word"]


class Word(str, Enum):
    """Base of the word enumerations: ``Member == "word"``, ``str(Member) == "word"``,
    ``f"{Member}" == "word"``, ``repr(Member) == "'word'"`` and
    ``json.dumps(Member) == '"word"'``."""

    def __str__(self) -> str:
        return str(self.value)

    def __repr__(self) -> str:
        # shown as the word it equals: a result printed in a notebook or a doctest reads
        # 'certified', not <Verdict.CERTIFIED: 'certified'>
        return repr(self.value)

    def __format__(self, spec: str) -> str:
        return format(str(self.value), spec)
