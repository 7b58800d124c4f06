"""The reproduction report: eigenvalue pairing, errata kept in step with the docs, labels."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from helpers import check_reproduction_report

from rpgeom.app.plotting import greek
from rpgeom.app.reproduce import ERRATA, SCENARIOS, _match, _worst, reproduce

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _recorded_errata() -> list[tuple[str, str]]:
    text = (DOCS / "errata.rst").read_text()
    section = text[text.index(".. _errata-recorded:"):text.index(".. _errata-heavy-top:")]
    lines = section.splitlines()
    out: list[tuple[str, list[str]]] = []
    for i, line in enumerate(lines[:-1]):
        if line and not line[0].isspace() and lines[i + 1].startswith("   "):
            out.append((line, []))
        elif out and line.startswith("   "):
            out[-1][1].append(line)
        elif out and line and not line[0].isspace():
            break
    return [(term, " ".join(body)) for term, body in out]


def _decimals(text: str) -> set[str]:
    return set(re.findall(r"\d+\.\d+", text))


def test_errata_rst_lists_the_report_errata_in_order_with_the_same_numbers() -> None:
    recorded = _recorded_errata()
    assert [t.lower() for t, _ in recorded] == [t.lower() for t, _ in ERRATA]
    for (topic, text), (_, body) in zip(ERRATA, recorded, strict=True):
        assert _decimals(text) <= _decimals(body), topic


def test_report_states_the_log_entropy_errata_in_words() -> None:
    topics = {t for t, _ in ERRATA}
    assert {"log-entropy eigenvalues", "log-entropy stability criterion"} <= topics
    crit = dict(ERRATA)["log-entropy stability criterion"]
    assert "(L3*)² > 4Γ3*I1ξ" in crit and "Counterexample" in crit


def test_optimal_pairing_of_figure_7() -> None:
    """Greedy pairing matched -0.0309 with -11.85 and printed an absolute deviation as a %."""
    printed = next(s for s in SCENARIOS if s.figure == 7).printed_eigenvalues
    assert printed is not None
    computed = [-124.8664, -124.8664, -0.0309, -0.0309, 0.0, 1e-16]
    rows = _match(printed, computed)  # type: ignore[arg-type]
    by_printed = {r["printed"][0]: r for r in rows}
    assert by_printed[-11.85]["computed"][0] == pytest.approx(-124.8664)
    assert by_printed[-11.85]["relative_deviation"] == pytest.approx(113.0164 / 11.85)
    assert by_printed[-0.317]["relative_deviation"] == pytest.approx(0.2861 / 0.317)
    zeros = [r for r in rows if r["printed"] == [0.0, 0.0]]
    assert len(zeros) == 2 and all("relative_deviation" not in r for r in zeros)
    assert _worst(rows) == pytest.approx(113.0164 / 11.85)


def test_pairing_up_to_conjugation() -> None:
    rows = _match((-0.25 + 2j,) * 4, [-0.25 + 1.9j, -0.25 - 1.9j] * 2)  # type: ignore[arg-type]
    assert all(r["relative_deviation"] == pytest.approx(0.1 / abs(-0.25 + 2j)) for r in rows)


def test_docs_cite_the_thesis_not_a_path() -> None:
    for page in DOCS.glob("*.rst"):
        assert "paper/metriplectic-heavy-top.tex" not in page.read_text(), page.name
    assert "Updike" in (DOCS / "errata.rst").read_text()


@pytest.mark.parametrize(("ascii_text", "shown"), [
    ("Gamma3*", "Γ3*"), ("(L3*)^2 >= 4 G3* I1 xi", "(L3*)² >= 4 Γ3* I1 ξ"),
    ("lam*log(Gamma1*L1)", "λ·log(Γ1·L1)"), ("Gamma.L", "Γ·L"), ("maximum", "maximum")])
def test_labels_use_greek_letters(ascii_text: str, shown: str) -> None:
    assert greek(ascii_text) == shown


def test_short_run_without_figures_has_every_claim(tmp_path: Path) -> None:
    """The whole report (figures' runs, relaxation and eigenvalues, curvature, errata, 4 x 4
    maps) in this process, without drawing the 14 figures; the console script's run with
    its figures is a slow test (test_cli.test_reproduce_short_run_has_every_claim)."""
    out = tmp_path / "res"
    rep = reproduce(out, t_final=10.0, n_out=100, progress=False, figures=False,
                    map_resolution=4)
    assert check_reproduction_report(out, resolution=4, figures=False) == rep
