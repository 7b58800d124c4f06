"""A named collection of identity checks: what a ``check_*`` law function returns."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import final

from rpgeom.core import display
from rpgeom.core.checks import CheckResult

__all__ = ["LawReport", "assert_report"]


@final
@dataclass(frozen=True)
class LawReport:
    """The outcome of every law checked on one object.

    Attributes
    ----------
    subject : str
        What was checked (``"algebra so3"``, ``"system heavy_top"``, ...).
    results : tuple of CheckResult
        One result per law, in the order they were checked; exact ones have
        ``tolerance=None``, sampled numerical ones state their tolerance.
    """

    subject: str
    results: tuple[CheckResult, ...]

    @property
    def holds(self) -> bool:
        return all(r.holds for r in self.results)

    def __bool__(self) -> bool:
        return self.holds

    def __iter__(self) -> Iterator[CheckResult]:
        return iter(self.results)

    def __getitem__(self, name: str) -> CheckResult:
        """The result of the law called ``name``."""
        for r in self.results:
            if r.name == name:
                return r
        raise KeyError(f"{self.subject}: no law named {name!r} "
                       f"(have: {', '.join(r.name for r in self.results)})")

    @property
    def names(self) -> list[str]:
        return [r.name for r in self.results]

    def failures(self) -> tuple[CheckResult, ...]:
        return tuple(r for r in self.results if not r.holds)

    def _repr_html_(self) -> str:
        rows = [(r.name, "holds" if r.holds else r.describe(),
                 "exact" if r.tolerance is None else f"tolerance {r.tolerance:g}")
                for r in self.results]
        verdict = "every law holds" if self.holds else f"{len(self.failures())} laws fail"
        return display.html_table(f"{self.subject}: {verdict}", ["law", "result", "how"], rows)

    def describe(self) -> str:
        """One line per law: ``holds`` or the first failing component and its residual."""
        return "\n".join([f"{self.subject}:"] + [f"  {r.describe()}" for r in self.results])


def assert_report(report: LawReport) -> None:
    """Raise :class:`AssertionError` naming the first failing law and its first residual."""
    bad = report.failures()
    if bad:
        more = f" (and {len(bad) - 1} more failing law(s))" if len(bad) > 1 else ""
        raise AssertionError(f"{report.subject}: {bad[0].describe()}{more}")
