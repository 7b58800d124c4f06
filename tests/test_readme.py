"""The README's promises: the two set-up commands, and its example runs as printed."""

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_states_the_two_setup_commands_and_ci_runs_the_test_one():
    text = README.read_text()
    assert "pip install -e . && rpgeom reproduce" in text
    assert 'pip install -e ".[test]" && pytest -q -n auto' in text
    ci = (README.parent / ".ci" / "run").read_text()
    assert 'pip install -e ".[test]" && pytest -q -n auto' in ci


def test_readme_example_runs(capsys):
    (code,) = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "1/4"  # R^{1212} of heavy_top, the paper's value
    assert out[1].endswith("asymptotically stable on the invariant level set")


def test_readme_links_exist():
    for link in re.findall(r"\]\(([^)]+)\)", README.read_text()):
        assert (README.parent / link).exists(), link
