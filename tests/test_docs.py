"""The documentation builds warning-free and its code examples run.

* ``test_sphinx_build``: ``sphinx-build -W -q -b html docs <tmp>`` exits 0 (Sphinx is the
  docs extra, ``pip install -e ".[docs]"``, which .ci/run installs for the slow step).
* ``test_page_examples``: for every page under ``docs/`` with code blocks, runs them in
  order in a fresh temporary directory: ``python`` blocks as doctests (outputs compared),
  ``console`` blocks line by line (``$ cmd`` must exit 0), and blocks with a ``:caption:``
  that is a file name (e.g. the TOML system files) are written to that file first.

  A page's ``python`` blocks and its ``console`` blocks are two tests (the console blocks
  read only the caption files and the repository, never what a python block made).

The console examples are runs of the console script in fresh interpreters (1.5 s of
imports each, and ``rpgeom reproduce`` on reproduction.rst takes minutes), the python
examples of tutorials.rst take ~15 s (batches, a dask cluster, two stability maps,
compiled each time) and the Sphinx build ~20 s of CPU: these are marked ``slow``, run by
.ci/run step 3 (``pytest -m slow``), not by the README's quick command. What they run is
tested in the quick run as well: the subcommands by ``test_cli.py`` (and the system files
by ``test_system_file.py``), the report of ``rpgeom reproduce`` by
``test_reproduction_report.py``, batches, dask and maps by ``test_batch.py`` and
``test_analysis.py``, the notebook by ``test_notebook.py``; and the python examples of the
other pages run in the quick run.
"""

from __future__ import annotations

import doctest
import importlib.util
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

_DIRECTIVE = re.compile(r"^(?P<indent>[ \t]*)\.\. code-block::[ \t]*(?P<lang>\S+)[ \t]*$")
_OPTION = re.compile(r"^[ \t]*:(?P<name>[\w-]+):[ \t]*(?P<value>.*)$")


@dataclass(frozen=True)
class Block:
    lang: str
    caption: str | None
    text: str
    lineno: int  # 1-based line of the first content line in the .rst file


def code_blocks(path: Path) -> list[Block]:
    """Every ``.. code-block::`` of an rst file, in order, with its dedented content."""
    lines = path.read_text(encoding="utf-8").splitlines()
    out: list[Block] = []
    i = 0
    while i < len(lines):
        m = _DIRECTIVE.match(lines[i])
        if not m:
            i += 1
            continue
        base = len(m.group("indent").expandtabs())
        lang, caption = m.group("lang"), None
        i += 1
        while i < len(lines) and (opt := _OPTION.match(lines[i])):
            if opt.group("name") == "caption":
                caption = opt.group("value").strip()
            i += 1
        body: list[str] = []
        start = i + 1
        while i < len(lines):
            line = lines[i]
            if line.strip() and len(line) - len(line.lstrip()) <= base:
                break
            body.append(line)
            i += 1
        while body and not body[0].strip():
            body.pop(0)
            start += 1
        while body and not body[-1].strip():
            body.pop()
        indent = min(len(x) - len(x.lstrip()) for x in body if x.strip()) if body else 0
        out.append(Block(lang, caption, "\n".join(x[indent:] for x in body) + "\n", start))
    return out


def _pages_with_examples() -> list[Path]:
    return sorted(p for p in DOCS.glob("*.rst")
                  if any(b.lang in ("python", "console") for b in code_blocks(p)))


#: Pages whose python examples are long runs as well (see the module docstring).
SLOW_PYTHON_PAGES = ("tutorials.rst",)


def _page_params() -> list:
    """(page, kind) for every kind of example a page has; console examples are slow, and so
    are the python examples of :data:`SLOW_PYTHON_PAGES`."""
    out = []
    for page in _pages_with_examples():
        langs = {b.lang for b in code_blocks(page)}
        for kind in ("python", "console"):
            if kind in langs:
                slow = kind == "console" or page.name in SLOW_PYTHON_PAGES
                out.append(pytest.param(page, kind, id=f"{page.name}-{kind}",
                                        marks=[pytest.mark.slow] if slow else []))
    return out


def test_every_page_with_examples_is_tested() -> None:
    assert {p.values[0] for p in _page_params()} == set(_pages_with_examples())
    assert sum(p.values[1] == "python" and not p.marks for p in _page_params()) >= 6


def test_tutorials_have_examples() -> None:
    blocks = code_blocks(DOCS / "tutorials.rst")
    assert sum(b.lang == "python" for b in blocks) >= 5
    assert any(b.lang == "console" for b in blocks)
    assert all(b.text.lstrip().startswith(">>>") for b in blocks if b.lang == "python"), \
        "python blocks must be doctests (>>> prompts) so that their outputs are checked"


@pytest.mark.slow
def test_sphinx_build(tmp_path: Path) -> None:
    # Sphinx is in the docs extra, which .ci/run installs for this (slow) test: its absence
    # is a broken set-up, not a reason to skip
    assert importlib.util.find_spec("sphinx") is not None, \
        'Sphinx is not installed (pip install -e ".[docs]")'

    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", str(DOCS),
         str(tmp_path / "html"), "-d", str(tmp_path / "doctrees")],
        capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, f"sphinx-build failed:\n{proc.stdout}\n{proc.stderr}"
    assert (tmp_path / "html" / "index.html").exists()
    # the docs read offline: MathJax comes from _static, no script from the network
    theory = (tmp_path / "html" / "theory.html").read_text()
    scripts = re.findall(r'<script[^>]*src="([^"]+)"', theory)
    assert "_static/mathjax/tex-chtml.js" in scripts, scripts
    assert not [s for s in scripts if "//" in s], scripts
    assert (tmp_path / "html" / "_static" / "mathjax" / "tex-chtml.js").stat().st_size > 10**5
    # the command-line reference is generated from the parser: every subcommand and option
    reference = html_text((tmp_path / "html" / "cli_reference.html").read_text())
    missing = [f"{sub} {opt}" for sub, opts in parser_options().items() for opt in [sub, *opts]
               if opt not in reference]
    assert not missing, f"cli_reference.html lacks {missing}"


def html_text(page: str) -> str:
    """The text of an HTML page: tags dropped, entities decoded."""
    import html

    return html.unescape(re.sub(r"<[^>]+>", " ", page))


def parser_options() -> dict[str, list[str]]:
    """Each subcommand of ``rpgeom`` and its option strings, read from the parser."""
    import argparse

    from rpgeom.app.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return {name: [o for a in p._actions if not isinstance(a, argparse._HelpAction)
                   for o in a.option_strings]
            for name, p in sub.choices.items()}


def test_the_cli_reference_is_generated_from_the_parser() -> None:
    """The quick half of the completeness check (the slow build renders it): the page is the
    sphinx-argparse directive over build_parser, listed in the index, with the extension on."""
    page = (DOCS / "cli_reference.rst").read_text()
    assert ".. argparse::" in page and ":func: build_parser" in page
    assert ":module: rpgeom.app.cli" in page
    assert "cli_reference" in (DOCS / "index.rst").read_text()
    assert '"sphinxarg.ext"' in (DOCS / "conf.py").read_text()
    assert len(parser_options()) >= 11  # every subcommand is a parser the directive walks


def _commands(block: Block) -> list[tuple[int, str, list[str]]]:
    """``(line offset, command, shown output lines)`` for every ``$ command`` of a block."""
    out: list[tuple[int, str, list[str]]] = []
    for n, line in enumerate(block.text.splitlines()):
        if line.startswith("$ "):
            out.append((n, line[2:], []))
        elif out and line.strip():
            out[-1][2].append(line)
    return out


def _run_console(block: Block, page: Path, cwd: Path) -> None:
    """Run each ``$ command``; it must exit 0, unless its shown output is an
    ``rpgeom: error: ...`` line: then it must exit 2 with exactly that message."""
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    have_cc = shutil.which("cc", path=env["PATH"]) is not None
    built_controller = False
    for n, cmd, shown in _commands(block):
        argv = shlex.split(cmd)
        if argv[0] == "rpgeom":
            argv = [sys.executable, "-m", "rpgeom", *argv[1:]]
        elif argv[0] == "cc" and not have_cc:
            continue  # no C compiler here: the build and run lines are not checked
        elif argv[0].endswith("controller") and not built_controller:
            continue
        proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                              timeout=600)
        where = f"{page.name}:{block.lineno + n}: `{cmd}`"
        if shown and shown[0].startswith("rpgeom: error:"):
            assert proc.returncode == 2, f"{where} exited {proc.returncode}, expected 2"
            assert proc.stderr.strip() == "\n".join(shown).strip(), (
                f"{where}: stderr differs from the documented message:\n{proc.stderr}")
            continue
        assert proc.returncode == 0, (
            f"{where} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
        if argv[0] == "cc":
            built_controller = True


@pytest.mark.parametrize("page,kind", _page_params())
def test_page_examples(page: Path, kind: str, tmp_path: Path,
                       monkeypatch: pytest.MonkeyPatch) -> None:
    # The examples are written to run from the repository root; give them one in tmp_path.
    (tmp_path / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    globs: dict[str, object] = {"__name__": f"docs_{page.stem}"}
    parser = doctest.DocTestParser()
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    for block in code_blocks(page):
        if block.caption and re.fullmatch(r"[\w.-]+\.\w+", block.caption):
            (tmp_path / block.caption).write_text(block.text, encoding="utf-8")
        if block.lang != kind:
            continue
        if block.lang == "python":
            test = parser.get_doctest(block.text, globs, f"{page.name}:{block.lineno}",
                                      str(page), block.lineno - 1)
            report: list[str] = []
            runner = doctest.DocTestRunner(optionflags=flags)
            runner.run(test, out=report.append, clear_globs=False)
            globs = test.globs  # DocTest works on a copy; carry the names to the next block
            assert runner.failures == 0, "".join(report)
        elif block.lang == "console":
            _run_console(block, page, tmp_path)


def test_the_plugin_template_builds_and_the_law_check_judges_it() -> None:
    """The template's example is a valid system; the one-call law check runs on it and finds
    what its docstring says: every law holds except the admissibility verdict (the gate's law)
    and S-dot >= 0 (sl(2,R) with the Euclidean metric is not admissible)."""
    from rpgeom_systems.template import build

    from rpgeom.testing import check_system

    system = build(a=1.0, b=2.0, lam=0.3)
    assert system.parameter_names == ["a", "b", "lam"]  # the order of the parameters mapping
    assert system.parameter_vector.tolist() == [1.0, 2.0, 0.3]
    report = check_system(system)
    failing = [r.name for r in report if not r.holds]
    assert failing == ["dissipation not proven indefinite", "entropy production >= 0"], failing


def test_every_option_the_cli_page_names_exists() -> None:
    """The hand-written page (docs/cli.rst) may only name options the parser has: a renamed
    or removed option shows up here (the generated reference covers the other direction)."""
    known = {o for opts in parser_options().values() for o in opts} | {"--version", "--help"}
    named = set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", (DOCS / "cli.rst").read_text()))
    assert named and not named - known, sorted(named - known)
