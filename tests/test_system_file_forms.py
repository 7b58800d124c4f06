"""File forms of what the Python API says: the Kulkarni–Nomizu bracket, the non-Casimir
opt-in, Casimir names (one rule), the scale's message and state families.

The Kulkarni–Nomizu matrix is derived by hand: with :math:`h = \\nabla H = (X, Y, 0)`,
:math:`M^{ik} = T^{ijkl}h_jh_l = \\sigma^{ik}(h\\cdot\\mu h) - (\\sigma h)^i(\\mu h)^k
+ \\mu^{ik}(h\\cdot\\sigma h) - (\\mu h)^i(\\sigma h)^k`; for :math:`\\sigma = I`,
:math:`\\mu = \\mathrm{diag}(2, 1, 1/2)` that is ``[[3Y^2, -3XY, 0], [-3XY, 3X^2, 0],
[0, 0, (5X^2 + 3Y^2)/2]]``.
"""

from __future__ import annotations

import pickle
import re
from pathlib import Path

import numpy as np
import pytest
import sympy

from rpgeom import EuclideanMetric, LiePoisson, MetriplecticSystem, algebras
from rpgeom.app.cli import main
from rpgeom.compile.identifiers import check_casimir_name
from rpgeom.geometry.brackets import KulkarniNomizuBracket
from rpgeom.io.system_file import SystemFileError, load_system

DATA = Path(__file__).parent / "data" / "system_files"
DOCS = Path(__file__).resolve().parents[1] / "docs"

HEIS = """\
name = "heis"
algebra = "heisenberg"
coordinates = ["X", "Y", "T"]

[expressions]
hamiltonian = "(X**2 + Y**2)/2"
entropy = "T**2/2"

[casimirs]
T = "T"

[bracket]
kind = "kulkarni_nomizu"
sigma = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
mu = [[2, 0, 0], [0, 1, 0], [0, 0, "1/2"]]
"""


def write(tmp_path: Path, text: str, name: str = "system.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def heisenberg(casimirs=None, four_bracket=None, **kw) -> MetriplecticSystem:
    poisson = LiePoisson(algebras.get("heisenberg"), coord_names=("X", "Y", "T"))
    x, y, t = poisson.coords
    return MetriplecticSystem(name="heis", poisson=poisson, metric=EuclideanMetric(3),
                              hamiltonian=(x**2 + y**2) / 2, entropy=t**2 / 2,
                              casimirs=casimirs, four_bracket=four_bracket, **kw)


# -- 3. the Kulkarni–Nomizu bracket -----------------------------------------------------

def test_kulkarni_nomizu_bracket_matches_the_hand_matrix_and_the_python_api(tmp_path, capsys):
    s = load_system(write(tmp_path, HEIS))
    x, y, t = s.coords
    assert isinstance(s.four_bracket, KulkarniNomizuBracket)
    hand = sympy.Matrix([[3 * y**2, -3 * x * y, 0], [-3 * x * y, 3 * x**2, 0],
                         [0, 0, (5 * x**2 + 3 * y**2) / 2]])
    assert (s.dissipation_matrix - hand).applyfunc(sympy.expand) == sympy.zeros(3, 3)
    half = sympy.Rational(1, 2)
    python = heisenberg({"T": t}, KulkarniNomizuBracket(sympy.eye(3), sympy.diag(2, 1, half),
                                                        coords=(x, y, t)))
    assert s.equations == python.equations
    assert s.admissibility.verdict == "certified" and "Kulkarni-Nomizu" in s.admissibility.reason
    assert main(["check", str(write(tmp_path, HEIS))]) == 0
    assert "Kulkarni-Nomizu bracket of positive semi-definite" in capsys.readouterr().out


def test_bracket_table_may_use_coordinates_and_parameters(tmp_path):
    text = HEIS.replace('mu = [[2, 0, 0], [0, 1, 0], [0, 0, "1/2"]]',
                        'mu = [["c", 0, 0], [0, "1 + T**2", 0], [0, 0, 1]]') + \
        "\n[parameters]\nc = 2.0\n"
    s = load_system(write(tmp_path, text))
    x, y, t = s.coords
    c = s.parameter_symbols[0]
    assert s.four_bracket.mu == sympy.diag(c, 1 + t**2, 1)


@pytest.mark.parametrize("old, new, match, line_of", [
    ('kind = "kulkarni_nomizu"', 'kind = "kulkarni"', "unknown bracket kind 'kulkarni' \\(did "
     "you mean 'kulkarni_nomizu'\\?\\)", "kind ="),
    ('mu = [[2, 0, 0], [0, 1, 0], [0, 0, "1/2"]]', 'mu = [[2, 1, 0], [0, 1, 0], [0, 0, 1]]',
     "bracket mu is not symmetric", "mu ="),
    ('mu = [[2, 0, 0], [0, 1, 0], [0, 0, "1/2"]]', "", "needs 'sigma' and 'mu'.*'mu' is "
     "missing", "kind ="),
    ('sigma = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]', "sigma = [[1, 0], [0, 1]]",
     "bracket sigma must be a square 3x3 matrix", "sigma ="),
    ('kind = "kulkarni_nomizu"', 'kind = "curvature"', "kind 'curvature' takes no 'sigma'",
     "sigma ="),
    ('mu = [[2, 0, 0], [0, 1, 0], [0, 0, "1/2"]]', 'mu = [[2, 0, 0], [0, 1, 0], [0, 0, "q"]]',
     "'bracket.mu': unknown name 'q'", "mu ="),
])
def test_bracket_errors_name_the_line(tmp_path, old, new, match, line_of):
    text = HEIS.replace(old, new)
    with pytest.raises(SystemFileError, match=match) as info:
        load_system(write(tmp_path, text))
    lines = text.splitlines()
    assert info.value.line == next(i for i, x in enumerate(lines, 1) if x.startswith(line_of))


# -- 4. the non-Casimir opt-in ----------------------------------------------------------

def test_non_casimir_entropy_needs_the_opt_in_key(tmp_path):
    text = HEIS.replace('entropy = "T**2/2"', 'entropy = "X**2/2"')
    with pytest.raises(SystemFileError, match="is not a Casimir.*allow_non_casimir_entropy"):
        load_system(write(tmp_path, text))
    s = load_system(write(tmp_path, "allow_non_casimir_entropy = true\n" + text))
    assert s.allow_non_casimir_entropy is True
    assert not s.admissibility.entropy_is_casimir and not s.admissibility.metriplectic
    # J dS = (0, X T, 0) by hand: {Y, S} = J^{21} dS/dX = T X
    assert s.poisson.hamiltonian_vector_field(s.entropy) == [0, s.coords[0] * s.coords[2], 0]
    with pytest.raises(SystemFileError, match="'allow_non_casimir_entropy' must be true or "
                                              "false, got an integer 1") as info:
        load_system(write(tmp_path, "allow_non_casimir_entropy = 1\n" + text))
    assert info.value.line == 1


# -- 5. one rule for Casimir names ------------------------------------------------------

def test_casimir_named_like_a_coordinate_is_accepted_by_file_and_python(tmp_path):
    s = load_system(write(tmp_path, HEIS))
    python = heisenberg({"T": heisenberg().coords[2]})
    assert list(s.casimirs) == list(python.casimirs) == ["T"]
    traj = s.simulate([1.0, 0.0, 0.5], 0.5, n_out=5, method="midpoint_unrolled")
    assert traj.ok and "T" in traj.invariants
    np.testing.assert_allclose(traj.invariants["T"], traj.z[:, 2])


@pytest.mark.parametrize("name", ["z", "p", "x0", "xf", "H", "S", "x */ y", "int", "", "Ｌ2",
                                  "a" * 65])
def test_bad_casimir_names_get_one_message_from_file_and_python(tmp_path, name):
    with pytest.raises(ValueError) as rule:
        check_casimir_name(name)
    t = heisenberg().coords[2]
    with pytest.raises(ValueError) as python:
        heisenberg({name: t})
    text = HEIS.replace('T = "T"', f'"{name}" = "T"')
    with pytest.raises(SystemFileError) as from_file:
        load_system(write(tmp_path, text))
    assert str(python.value) == from_file.value.problem == str(rule.value)


def test_casimir_rule_accepts_display_names():
    for name in ("T", "Gamma^2", "Gamma.L", "C1", "I1"):
        assert check_casimir_name(name) == name


# -- 6. the scale's message -------------------------------------------------------------

def test_negative_scale_is_refused_without_claiming_the_entropy_would_fall(tmp_path):
    text = ('name = "b4"\nalgebra = "bianchi_VI:h=2"\ncoordinates = ["x1", "x2", "x3"]\n'
            'dissipation_scale = -1\n[expressions]\nhamiltonian = "(x1**2 + x2**2 + x3**2)/2"\n')
    with pytest.raises(SystemFileError) as info:
        load_system(write(tmp_path, text))
    msg = info.value.problem
    assert "the dissipation scale must be positive, got -1 = -1" in msg
    assert "convention is s > 0" in msg and "admissibility verdict decides" in msg
    assert "makes the entropy decrease" not in msg


# -- families: the hooks of `rpgeom map` --------------------------------------------------

def test_tutorial_file_is_the_one_the_tutorial_shows():
    page = (DOCS / "tutorial_system_file.rst").read_text(encoding="utf-8")
    after = page.split("   :caption: sqrt_top.toml\n", 1)[1].splitlines()
    body = []
    for line in after:  # the indented block, up to the first line back at the margin
        if line.strip() and not line.startswith("   "):
            break
        body.append(line[3:])
    assert "\n".join(body).strip() == (DATA / "sqrt_top.toml").read_text(encoding="utf-8").strip()


def test_family_table_gives_the_states_and_tests_of_the_hand_formula():
    s = load_system(DATA / "sqrt_top.toml")
    fam = s.families["tilt_spin"]
    assert (fam.a_label, fam.b_label) == ("tilt angle of Gamma [rad]", "initial spin L3")
    assert (fam.target, fam.other, dict(fam.defaults)) == ("upright", "inverted/other",
                                                           {"g": 3.0, "l1": 0.1})
    a, b = np.array([0.2, 1.0]), np.array([2.0, 5.0])
    z0, z_eq, opts = fam.build(a, b, {"g": 2.0})
    hand = np.column_stack([np.full(2, 0.1), np.zeros(2), b, 2 * np.sin(a), np.zeros(2),
                            2 * np.cos(a)])
    np.testing.assert_allclose(z0, hand, rtol=1e-15)
    assert z_eq is None and opts == {"g": 2.0, "l1": 0.1}
    ends = np.array([[0, 0, 4, 0, 0, 3.0], [0, 0, 4, 0.3, 0.4, -3.0]])
    np.testing.assert_allclose(fam.side(ends), [3.0, -3.0])
    assert fam.aligned(ends, 1e-3).tolist() == [True, False]  # deviation 0 and 0.5/sqrt(9.25)
    assert fam.aligned(ends, 0.2).tolist() == [True, True]
    back = pickle.loads(pickle.dumps(s))
    np.testing.assert_allclose(back.families["tilt_spin"].build(a, b)[0][:, 3], 3 * np.sin(a))
    with pytest.raises(ValueError, match="has no option 'gamma'"):
        fam.build(a, b, {"gamma": 1.0})


@pytest.mark.parametrize("old, new, match", [
    ('start = ["l1", "0", "b", "g*sin(a)", "0", "g*cos(a)"]', 'start = ["l1", "0", "b"]',
     "'families.tilt_spin.start' must be an array of 6 expressions"),
    ('start = ["l1", "0", "b", "g*sin(a)", "0", "g*cos(a)"]',
     'start = ["L1", "0", "b", "g*sin(a)", "0", "g*cos(a)"]',
     "'families.tilt_spin.start': unknown name 'L1'"),
    ('side = "G3"', 'side = "a"', "'families.tilt_spin.side': unknown name 'a'"),
    ('target = "upright"', 'targets = "upright"', "unknown key 'targets' in "
     "\\[families.tilt_spin\\]"),
    ("options = { g = 3.0, l1 = 0.1 }", "options = { a = 3.0 }", "family option 'a' clashes"),
    ("options = { g = 3.0, l1 = 0.1 }", 'options = { g = "3" }', "family option g must be a "
     "finite number"),
    ('start = ["l1", "0", "b", "g*sin(a)", "0", "g*cos(a)"]', "", "needs 'start'"),
])
def test_family_errors_name_the_line(tmp_path, old, new, match):
    text = (DATA / "sqrt_top.toml").read_text(encoding="utf-8")
    assert old in text
    bad = text.replace(old, new)
    with pytest.raises(SystemFileError, match=match) as info:
        load_system(write(tmp_path, bad))
    key = re.match(r"\s*(\w+)", new or "[families.tilt_spin]").group(1) if new else None
    lines = bad.splitlines()
    expected = (lines.index("[families.tilt_spin]") + 1 if key is None
                else next(i for i, x in enumerate(lines, 1) if x.startswith(key)))
    assert info.value.line == expected
