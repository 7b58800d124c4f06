r"""The one gate: the admissibility rule every door applies before it runs a model.

A model's dissipation is judged once (:attr:`admissibility`, an
:class:`rpgeom.dynamics.admissibility.Admissibility`); every door that runs it — Python
:func:`rpgeom.dynamics.integrate.simulate` (and ``system.simulate``), ``relax``,
:func:`rpgeom.simulate_batch`, the stability maps, the C export, ``rpgeom.testing`` and
every subcommand of the command line — calls :func:`admit_run` with the same rule:

``violated``
    refused with :class:`IndefiniteDissipationError` (a ``ValueError``) that states the
    witness, unless the caller opts in with ``allow_indefinite=True``
    (``--allow-indefinite`` on the command line); an opted-in run is then watched by the
    entropy monitor, whose status ``entropy_decreased`` shows where :math:`\dot S < 0`.
``undecided``
    runs; the entropy monitor watches it (no proof either way).
``certified``
    runs.

Two facts travel with the verdict as warnings (:class:`AdmissibilityWarning`), emitted
at every door that runs the model: an entropy that is not a Casimir (the model was built
with the explicit opt-in ``allow_non_casimir_entropy=True``, so the split is not
metriplectic) and a dissipation that vanishes identically (a flat metric: the model is
Hamiltonian). ``rpgeom check`` reports the same verdict and exits 1 on ``violated``.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

from rpgeom.dynamics.admissibility import VIOLATED

if TYPE_CHECKING:
    from rpgeom.dynamics.admissibility import Admissibility

__all__ = ["admit_run", "IndefiniteDissipationError", "AdmissibilityWarning", "OPT_IN"]

#: How the opt-in is spelled, for messages (Python keyword / command-line flag).
OPT_IN = "allow_indefinite=True (--allow-indefinite on the command line)"


class IndefiniteDissipationError(ValueError):
    """A run refused because the model's dissipation is proven indefinite."""


class AdmissibilityWarning(UserWarning):
    """A model runs although its dissipation is degenerate or not metriplectic."""


def admit_run(model: Any, door: str, allow_indefinite: bool = False,
              stacklevel: int = 3) -> Admissibility:
    """Apply the gate (see the module docstring) for ``door`` (e.g. ``"simulate"``).

    Returns the verdict; raises :class:`IndefiniteDissipationError` for a violated one
    without the opt-in.
    """
    verdict = model.admissibility
    if verdict.verdict == VIOLATED and not allow_indefinite:
        raise IndefiniteDissipationError(
            f"{door}: {model.name}: {verdict.summary()}; refusing to run a model whose "
            f"entropy can decrease (pass {OPT_IN} to run it anyway)")
    notes = list(verdict.warnings)
    if not verdict.entropy_is_casimir:
        notes.append("the entropy is not a Casimir: the model is not metriplectic "
                     "(built with allow_non_casimir_entropy=True)")
    for note in notes:
        warnings.warn(f"{model.name}: {note}", AdmissibilityWarning, stacklevel=stacklevel)
    return verdict
