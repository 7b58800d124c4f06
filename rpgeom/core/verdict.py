r"""The verdict vocabulary of admissibility, defined once.

Whether a metriplectic form :math:`(F, G) = (F, H; G, H)` is positive semi-definite is
answered with one of three words, by the exact decision of
:mod:`rpgeom.dynamics.admissibility` and by the operator curvature's
:meth:`~rpgeom.geometry.operator_curvature.OperatorCurvature.dissipation_verdict`:

``certified``  an exact proof that :math:`(F, F) \ge 0`;
``violated``   an exact witness state and covector with :math:`(F, F) < 0`;
``undecided``  neither (the evidence is said with it).
"""

from __future__ import annotations

from rpgeom.core.words import Word

__all__ = ["Verdict", "CERTIFIED", "VIOLATED", "UNDECIDED"]


class Verdict(Word):
    """One admissibility verdict; a member equals, prints and serialises as its word."""

    CERTIFIED = "certified"
    VIOLATED = "violated"
    UNDECIDED = "undecided"


CERTIFIED = Verdict.CERTIFIED
VIOLATED = Verdict.VIOLATED
UNDECIDED = Verdict.UNDECIDED
