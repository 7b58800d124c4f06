"""Tests of TOML system files, :mod:`rpgeom.io.system_file` and its CLI use."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

import pytest
import sympy

from rpgeom import ConstantMetric, EuclideanMetric, LiePoisson, algebras
from rpgeom.app.cli import main as cli_main
from rpgeom.dynamics.system import MetriplecticSystem, parameter_symbols
from rpgeom.geometry.metric import MetricField
from rpgeom.io.system_file import SystemFileError, load_system

DATA = Path(__file__).parent / "data" / "system_files"
REPO = Path(__file__).resolve().parents[1]

# The base of the bad-file variants: a valid file (checked by test_base_is_valid).
BASE = """\
name = "body"
algebra = "so3"
coordinates = ["L1", "L2", "L3"]

[parameters]
I1 = 1.0
I2 = 2.0

[expressions]
hamiltonian = "L1**2/(2*I1) + L2**2/(2*I2) + L3**2/2"
entropy = "(L1**2 + L2**2 + L3**2)/2"

[metric]
kind = "euclidean"
"""

SC_BASE = """\
name = "body"
coordinates = ["L1", "L2", "L3"]

[algebra]
structure_constants = [[1, 2, 3, 1], [2, 3, 1, 1], [3, 1, 2, 1]]

[expressions]
hamiltonian = "L1**2 + L2**2/2 + L3**2/3"
"""


def variant(old: str, new: str, base: str = BASE) -> str:
    assert old in base, old
    return base.replace(old, new, 1)


def write(tmp_path: Path, text: str, name: str = "system.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def line_containing(text: str, fragment: str) -> int:
    hits = [no for no, line in enumerate(text.splitlines(), 1) if fragment in line]
    assert hits, fragment
    return hits[0]


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rpgeom", *args], capture_output=True,
                          text=True, cwd=cwd or REPO, timeout=300)


def rigid_body_by_hand(name: str, inertia: list[str], scale=1, lam=False, metric=None,
                       casimirs=None) -> MetriplecticSystem:
    poisson = LiePoisson(algebras.get("so3"), sign=-1, coord_names=("L1", "L2", "L3"))
    l1, l2, l3 = poisson.coords
    names = list(dict.fromkeys(inertia)) + (["lam"] if lam else [])
    syms = dict(zip(names, parameter_symbols(names), strict=True))
    i1, i2, i3 = (syms[n] for n in inertia)
    c = l1**2 + l2**2 + l3**2
    values = {"I1": 1.0, "I2": 2.0, "I3": 3.0, "lam": 0.1}
    return MetriplecticSystem(
        name=name, poisson=poisson, metric=metric or EuclideanMetric(3),
        hamiltonian=l1**2 / (2 * i1) + l2**2 / (2 * i2) + l3**2 / (2 * i3) if not lam
        else (l1**2 / i1 + l2**2 / i2 + l3**2 / i3) / 2,
        entropy=(syms["lam"] * c / 2) if lam else c / 2,
        parameters={n: values[n] for n in names}, dissipation_scale=scale, casimirs=casimirs)


# -- valid files -------------------------------------------------------------------

def test_minimal_form_matches_hand_built_system():
    s = load_system(DATA / "minimal.toml")
    hand = rigid_body_by_hand("my_body", ["I1", "I1", "I1"])
    assert isinstance(s, MetriplecticSystem)
    assert s.name == "my_body"
    assert s.state_names == ["L1", "L2", "L3"]
    assert s.parameters == {"I1": 1.0}
    assert s.coords == hand.coords
    assert s.hamiltonian == hand.hamiltonian
    assert s.entropy == hand.entropy
    assert s.poisson.matrix() == hand.poisson.matrix()
    assert s.metric.matrix() == sympy.eye(3)
    assert s.equations == hand.equations
    assert s.dissipation_matrix == hand.dissipation_matrix
    # isotropic body: L is an equilibrium everywhere, exactly
    assert s.equations == [0, 0, 0]


def test_coordinates_are_the_lie_poisson_symbols():
    s = load_system(DATA / "minimal.toml")
    assert s.coords == LiePoisson(algebras.get("so3"), coord_names=("L1", "L2", "L3")).coords
    assert all(z.is_real for z in s.coords)
    assert s.hamiltonian.free_symbols == set(s.coords) | set(parameter_symbols(["I1"]))


def test_full_rigid_body_file_matches_hand_built_and_registered_system():
    s = load_system(DATA / "rigid_body.toml")
    hand = rigid_body_by_hand("rigid_body_file", ["I1", "I2", "I3"], scale=4, lam=True,
                              casimirs={"L^2": sympy.Symbol("L1", real=True)**2
                                        + sympy.Symbol("L2", real=True)**2
                                        + sympy.Symbol("L3", real=True)**2})
    assert s.equations == hand.equations
    assert s.equations != [0, 0, 0]
    assert s.dissipation_scale == 4
    assert s.description.startswith("free rigid body")
    assert list(s.casimirs) == ["L^2"]
    assert list(s.conserved) == ["H"] and list(s.driven) == ["L^2"]
    assert s.parameter_names == ["I1", "I2", "I3", "lam"]
    from rpgeom_systems.rigid_body import build

    reg = build()
    assert [sympy.expand(a - b) for a, b in zip(s.equations, reg.equations, strict=True)] == [0] * 3


def test_structure_constants_table_equals_registered_so3():
    s = load_system(DATA / "so3_structure_constants.toml")
    so3 = algebras.get("so3")
    alg = s.poisson.algebra
    assert alg.constants == so3.constants
    assert alg.basis == ("e1", "e2", "e3")
    assert alg.name == "so3_by_hand"
    assert s.poisson.matrix() == LiePoisson(so3, coord_names=("L1", "L2", "L3")).matrix()


def test_structure_constants_both_orders_and_zero_rows_accepted(tmp_path):
    text = variant("[[1, 2, 3, 1], [2, 3, 1, 1], [3, 1, 2, 1]]",
                   "[[1, 2, 3, 1], [2, 1, 3, -1], [2, 3, 1, \"1\"], [3, 1, 2, 1], [1, 1, 2, 0]]",
                   SC_BASE)
    s = load_system(write(tmp_path, text))
    assert s.poisson.algebra.constants == algebras.get("so3").constants


def test_structure_constants_with_abelian_tail_use_coordinate_count(tmp_path):
    # Heisenberg: [x, y] = z; the table alone does not reveal dimension 3 ... it does, but an
    # abelian R^2 extension needs the coordinate count: 5 coordinates, 1 bracket.
    text = variant('coordinates = ["L1", "L2", "L3"]', 'coordinates = ["x", "y", "z", "u", "v"]',
                   SC_BASE)
    text = variant("[[1, 2, 3, 1], [2, 3, 1, 1], [3, 1, 2, 1]]", "[[1, 2, 3, 1]]", text)
    text = variant('"L1**2 + L2**2/2 + L3**2/3"', '"x**2 + y**2 + u*v"', text)
    s = load_system(write(tmp_path, text))
    assert s.dim == 5
    x, y, z, u, v = s.coords
    assert s.poisson.matrix()[0, 1] == -z
    assert s.poisson.algebra.constants == {(0, 1, 2): 1, (1, 0, 2): -1}


def test_matrices_version_of_so3():
    s = load_system(DATA / "so3_matrices.toml")
    so3 = algebras.get("so3")
    assert s.poisson.algebra.constants == so3.constants
    ref = load_system(DATA / "so3_structure_constants.toml")
    assert s.equations == ref.equations


def test_matrices_with_string_entries(tmp_path):
    # sl(2) from H, E, F with an exact string entry; [H, E] = 2E
    text = variant("structure_constants = [[1, 2, 3, 1], [2, 3, 1, 1], [3, 1, 2, 1]]",
                   'matrices = [[["1/1", 0], [0, -1]], [[0, 1], [0, 0]], [[0, 0], [1, 0]]]\n'
                   'basis = ["H", "E", "F"]', SC_BASE)
    s = load_system(write(tmp_path, text))
    assert s.poisson.algebra.constants == algebras.get("sl2").constants
    assert s.poisson.algebra.basis == ("H", "E", "F")


def test_constant_metric():
    s = load_system(DATA / "constant_metric.toml")
    half = sympy.Rational(1, 2)
    assert isinstance(s.metric, ConstantMetric)
    assert s.metric.matrix() == sympy.Matrix([[2, half, 0], [half, 1, 0], [0, 0, 3]])
    hand = rigid_body_by_hand("x", ["I1", "I2", "I3"],
                              metric=ConstantMetric([[2, half, 0], [half, 1, 0], [0, 0, 3]]))
    assert s.equations == hand.equations
    assert s.equations != load_system(DATA / "so3_structure_constants.toml").equations


def test_field_metric():
    s = load_system(DATA / "field_metric.toml")
    l1 = s.coords[0]
    assert isinstance(s.metric, MetricField)
    assert s.metric.matrix() == sympy.diag(1 + l1**2, 1, 1)
    assert not s.metric.is_constant()
    hand = rigid_body_by_hand("x", ["I1", "I2", "I3"],
                              metric=MetricField(sympy.diag(1 + l1**2, 1, 1), coords=s.coords))
    assert s.equations == hand.equations
    # energy is still conserved exactly: dH/dt = 0
    dh = sum(sympy.diff(s.hamiltonian, z) * f for z, f in zip(s.coords, s.equations, strict=True))
    assert sympy.cancel(dh) == 0


def test_killing_metric_and_parse_spec_algebra(tmp_path):
    text = variant('algebra = "so3"', 'algebra = "so:n=3"')
    text = variant('kind = "euclidean"', 'kind = "killing"', text)
    s = load_system(write(tmp_path, text.replace("L1", "M12").replace("L2", "M13")
                          .replace("L3", "M23")))
    assert s.metric.matrix() == -2 * sympy.eye(3)  # Killing form of so(3)
    assert s.poisson.algebra.name == "so(3)"


def test_so4_spec_and_defaults(tmp_path):
    coords = ["M12", "M13", "M14", "M23", "M24", "M34"]
    text = (f'name = "top4"\nalgebra = "so:n=4"\ncoordinates = {json.dumps(coords)}\n'
            '[expressions]\nhamiltonian = "' + " + ".join(f"{c}**2" for c in coords) + '"\n')
    s = load_system(write(tmp_path, text))
    assert s.dim == 6
    assert s.entropy is None
    assert s.parameters == {}
    assert isinstance(s.metric, EuclideanMetric)
    assert s.dissipation_scale == 1
    assert len(s.casimirs) == 2  # so(4) has two quadratic Casimirs


def test_sign_scale_and_casimirs(tmp_path):
    text = variant('coordinates = ["L1", "L2", "L3"]',
                   'coordinates = ["L1", "L2", "L3"]\nsign = 1\ndissipation_scale = "2*I1"')
    text += '\n[casimirs]\nC = "L1**2 + L2**2 + L3**2"\n'
    s = load_system(write(tmp_path, text))
    ref = load_system(write(tmp_path, BASE, "base.toml"))
    assert s.poisson.matrix() == -ref.poisson.matrix()
    assert s.dissipation_scale == 2 * parameter_symbols(["I1"])[0]
    assert list(s.casimirs) == ["C"]
    text2 = variant('coordinates = ["L1", "L2", "L3"]',
                    'coordinates = ["L1", "L2", "L3"]\ndissipation_scale = 0.25')
    assert load_system(write(tmp_path, text2, "s2.toml")).dissipation_scale == sympy.Rational(1, 4)


def test_tutorial_e2_file_equals_registered_e2():
    s = load_system(DATA / "e2_tutorial.toml")
    assert s.poisson.algebra.constants == algebras.get("e2").constants
    assert s.poisson.algebra.basis == ("J", "P1", "P2")
    m, p1, p2 = s.coords
    (a,) = parameter_symbols(["a"])
    assert s.equations == [a * p1 * p2, m * p2, -m * p1]
    assert s.casimirs == {"C1": p1**2 + p2**2}


def test_missing_metric_table_means_euclidean(tmp_path):
    text = BASE.split("[metric]")[0]
    s = load_system(write(tmp_path, text))
    assert isinstance(s.metric, EuclideanMetric)
    assert s.equations == load_system(write(tmp_path, BASE, "with_metric.toml")).equations


def test_base_is_valid(tmp_path):
    s = load_system(write(tmp_path, BASE))
    assert s.name == "body" and s.parameter_names == ["I1", "I2"]
    assert load_system(write(tmp_path, SC_BASE, "sc.toml")).dim == 3


def test_accepts_str_and_path(tmp_path):
    path = write(tmp_path, BASE)
    assert load_system(str(path)).equations == load_system(path).equations


# -- CLI, valid files --------------------------------------------------------------

def test_cli_check_json():
    res = run_cli("check", str(DATA / "rigid_body.toml"), "--json")
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["system"] == "rigid_body_file"
    assert data["state"] == ["L1", "L2", "L3"]
    assert data["parameters"] == {"I1": 1.0, "I2": 2.0, "I3": 3.0, "lam": 0.1}
    assert data["conserved"] == ["H"] and data["driven"] == ["L^2"]


def test_cli_simulate_json():
    res = run_cli("simulate", "--file", str(DATA / "minimal.toml"), "--z0", "1,0.5,0.2",
                  "--t-final", "1", "--json")
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["system"] == "my_body"
    assert data["status"] == "completed"
    assert data["t_final"] == pytest.approx(1.0)
    # the isotropic body does not move
    assert data["final"] == pytest.approx([1.0, 0.5, 0.2], abs=1e-9)
    assert data["invariants"]["H"]["initial"] == pytest.approx((1 + 0.25 + 0.04) / 2)


def test_cli_simulate_rigid_body_file_relaxes():
    res = run_cli("simulate", "--file", str(DATA / "rigid_body.toml"), "--z0", "1,0.5,0.2",
                  "--t-final", "5", "--json")
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["invariants"]["H"]["max_abs_drift"] < 1e-8
    assert data["entropy"]["final"] > data["entropy"]["initial"]
    assert data["entropy"]["monotone"] is True


# -- bad files -------------------------------------------------------------------------
# (id, text, expected fragment, line fragment or None: the message must start with
#  "<file>:<n>: " where n is the first line containing the line fragment)

BAD = [
    ("missing-name", variant('name = "body"\n', ""), "missing required key 'name'", None),
    ("missing-coordinates", variant('coordinates = ["L1", "L2", "L3"]\n', ""),
     "missing required key 'coordinates'", None),
    ("missing-algebra", variant('algebra = "so3"\n', ""), "missing required key 'algebra'", None),
    ("missing-expressions", BASE.split("[expressions]")[0] + '[metric]\nkind = "euclidean"\n',
     "missing required table [expressions]", None),
    ("missing-hamiltonian", variant('hamiltonian = "L1**2/(2*I1) + L2**2/(2*I2) + L3**2/2"\n', ""),
     "[expressions] needs 'hamiltonian'", "[expressions]"),
    ("unknown-top-key", variant('name = "body"', 'name = "body"\ndissipation = 2'),
     "unknown key 'dissipation' at the top level (did you mean 'dissipation_scale'?)",
     "dissipation ="),
    ("unknown-table", variant("[metric]", "[metrc]"),
     "unknown table [metrc] at the top level (did you mean 'metric'?)", "[metrc]"),
    ("unknown-metric-key", variant('kind = "euclidean"', 'kind = "euclidean"\nknd = 1'),
     "unknown key 'knd' in [metric]", "knd ="),
    ("unknown-expression-key", variant("entropy =", "entrop ="),
     "unknown key 'entrop' in [expressions] (did you mean 'entropy'?)", "entrop ="),
    ("unknown-algebra-key", variant("structure_constants =", "structure_constant =", SC_BASE),
     "unknown key 'structure_constant' in [algebra]", "structure_constant ="),
    ("name-type", variant('name = "body"', "name = 3"), "'name' must be a string, got an integer",
     "name = 3"),
    ("name-not-identifier", variant('name = "body"', 'name = "my body"'),
     "must be an identifier", "name ="),
    ("coordinates-type", variant('coordinates = ["L1", "L2", "L3"]', 'coordinates = "L1"'),
     "'coordinates' must be a non-empty array of strings, got a string", "coordinates ="),
    ("coordinate-type", variant('["L1", "L2", "L3"]', '["L1", 2, "L3"]'),
     "coordinate must be a string, got an integer", "coordinates ="),
    ("coordinate-keyword", variant('["L1", "L2", "L3"]', '["L1", "lambda", "L3"]'),
     "coordinate 'lambda' is not a valid name", "coordinates ="),
    ("coordinate-function", variant('["L1", "L2", "L3"]', '["L1", "sin", "L3"]'),
     "clashes with the function sin()", "coordinates ="),
    ("algebra-type", variant('algebra = "so3"', "algebra = 3"),
     "'algebra' must be a string (registered name) or a table, got an integer", "algebra ="),
    ("algebra-unknown-name", variant('algebra = "so3"', 'algebra = "so33"'),
     "algebra 'so33'", "algebra ="),
    ("algebra-bad-spec", variant('algebra = "so3"', 'algebra = "so:n"'),
     "is not of the form key=value", "algebra ="),
    ("sign-value", variant('algebra = "so3"', 'algebra = "so3"\nsign = 2'),
     "'sign' must be -1 or 1, got 2", "sign ="),
    ("parameters-type", variant("[parameters]\nI1 = 1.0\nI2 = 2.0\n", "").replace(
        'name = "body"', 'name = "body"\nparameters = 3'),
     "'parameters' must be a table ([parameters]), got an integer", "parameters ="),
    ("hamiltonian-type", variant('hamiltonian = "L1**2/(2*I1) + L2**2/(2*I2) + L3**2/2"',
                                 'hamiltonian = ["L1"]'),
     "'expressions.hamiltonian' must be an expression string, got an array", "hamiltonian ="),
    ("metric-kind", variant('kind = "euclidean"', 'kind = "euclidian"'),
     "unknown metric kind 'euclidian' (did you mean 'euclidean'?)", "kind ="),
    ("metric-missing-matrix", variant('kind = "euclidean"', 'kind = "constant"'),
     "metric kind 'constant' needs 'matrix' (3x3)", "kind ="),
    ("metric-wrong-size", variant('kind = "euclidean"',
                                  'kind = "constant"\nmatrix = [[1, 0], [0, 1]]'),
     "metric matrix must be a square 3x3 matrix", "matrix ="),
    ("metric-not-square", variant('kind = "euclidean"',
                                  'kind = "constant"\nmatrix = [[1, 0, 0], [0, 1], [0, 0, 1]]'),
     "metric matrix must be a square 3x3 matrix", "matrix ="),
    ("metric-float-entry", variant('kind = "euclidean"', 'kind = "constant"\n'
                                   'matrix = [[1, 0, 0], [0, 0.5, 0], [0, 0, 1]]'),
     "metric entry must be exact", "matrix ="),
    ("metric-singular", variant('kind = "euclidean"', 'kind = "constant"\n'
                                'matrix = [[1, 1, 0], [1, 1, 0], [0, 0, 1]]'),
     "singular", "matrix ="),
    ("metric-field-singular", variant('kind = "euclidean"', 'kind = "field"\n'
                                      'matrix = [["L1", "L1", 0], ["L1", "L1", 0], [0, 0, 1]]'),
     "singular", "matrix ="),
    ("metric-not-symmetric", variant('kind = "euclidean"', 'kind = "constant"\n'
                                     'matrix = [[1, 1, 0], [0, 1, 0], [0, 0, 1]]'),
     "not symmetric", "matrix ="),
    ("metric-field-undeclared", variant('kind = "euclidean"', 'kind = "field"\n'
                                        'matrix = [["1 + L9**2", 0, 0], [0, 1, 0], [0, 0, 1]]'),
     "unknown name 'L9'", "matrix ="),
    ("sc-row-length", variant("[3, 1, 2, 1]]", "[3, 1, 2]]", SC_BASE),
     "structure_constants row 3 must be [i, j, k, value] (4 elements), got 3 elements",
     "structure_constants ="),
    ("sc-index-zero", variant("[1, 2, 3, 1]", "[0, 1, 2, 1]", SC_BASE),
     "index 0 is out of range (indices are 1-based integers 1..3)", "structure_constants ="),
    ("sc-index-high", variant("[2, 3, 1, 1]", "[2, 4, 1, 1]", SC_BASE),
     "structure_constants row 2: index 4 is out of range", "structure_constants ="),
    ("sc-float-value", variant("[2, 3, 1, 1]", "[2, 3, 1, 1.0]", SC_BASE),
     "structure_constants row 2 value must be exact", "structure_constants ="),
    ("sc-bad-string", variant("[2, 3, 1, 1]", '[2, 3, 1, "one"]', SC_BASE),
     "unknown name 'one'", "structure_constants ="),
    ("sc-contradiction", variant("[3, 1, 2, 1]]", "[3, 1, 2, 1], [2, 1, 3, 1]]", SC_BASE),
     "contradicts an earlier row", "structure_constants ="),
    ("sc-diagonal", variant("[3, 1, 2, 1]]", "[3, 1, 2, 1], [2, 2, 1, 1]]", SC_BASE),
     "[e2, e2] must be 0", "structure_constants ="),
    ("sc-jacobi", variant("[3, 1, 2, 1]]", "[3, 1, 2, 1], [1, 2, 1, 1]]", SC_BASE),
     "invalid algebra: Jacobi identity fails for the triple", "structure_constants ="),
    ("sc-both", variant("[3, 1, 2, 1]]", "[3, 1, 2, 1]]\nmatrices = [[[1]]]", SC_BASE),
     "exactly one of 'structure_constants' and 'matrices'", "[algebra]"),
    ("matrices-not-closed", variant(
        "structure_constants = [[1, 2, 3, 1], [2, 3, 1, 1], [3, 1, 2, 1]]",
        "matrices = [[[0, 1], [0, 0]], [[0, 0], [1, 0]], [[1, 0], [0, 1]]]", SC_BASE),
     "invalid algebra: span of the matrices is not closed", "matrices ="),
    ("matrices-sizes", variant(
        "structure_constants = [[1, 2, 3, 1], [2, 3, 1, 1], [3, 1, 2, 1]]",
        "matrices = [[[0, 1], [0, 0]], [[0, 0, 0], [1, 0, 0], [0, 0, 0]], [[1, 0], [0, -1]]]",
        SC_BASE),
     "matrix 2 must be a square 2x2 matrix", "matrices ="),
    ("dimension-mismatch", variant('["L1", "L2", "L3"]', '["L1", "L2", "L3", "L4"]'),
     "4 coordinates given but algebra 'so3' has dimension 3", "coordinates ="),
    ("undeclared-coordinate", variant("L3**2/2", "L4**2/2"),
     "'expressions.hamiltonian': unknown name 'L4'", "hamiltonian ="),
    ("undeclared-parameter", variant("L3**2/2", "L3**2/(2*I3)"),
     "unknown name 'I3' (declared: L1, L2, L3, I1, I2)", "hamiltonian ="),
    ("entropy-syntax", variant('entropy = "(L1**2 + L2**2 + L3**2)/2"', 'entropy = "L1^2"'),
     "'expressions.entropy': operator '^' is not allowed (use ** for powers)", "entropy ="),
    ("scale-undeclared", variant('algebra = "so3"', 'algebra = "so3"\ndissipation_scale = "k"'),
     "'dissipation_scale': unknown name 'k'", "dissipation_scale ="),
    ("casimir-undeclared", BASE + '\n[casimirs]\nC = "L1**2 + q"\n',
     "'casimirs.C': unknown name 'q'", "C ="),
    ("attribute-access", variant('entropy = "(L1**2 + L2**2 + L3**2)/2"',
                                 'entropy = "L1.__class__"'),
     "attribute access is not allowed", "entropy ="),
    ("lambda", variant('entropy = "(L1**2 + L2**2 + L3**2)/2"', 'entropy = "lambda: L1"'),
     "'expressions.entropy': lambda is not allowed", "entropy ="),
    ("lambda-call", variant('entropy = "(L1**2 + L2**2 + L3**2)/2"', 'entropy = "(lambda: 1)()"'),
     "only named functions can be called", "entropy ="),
    ("parameter-inf", variant("I2 = 2.0", "I2 = inf"), "parameter I2 = inf is not a finite number",
     "I2 = inf"),
    ("parameter-nan", variant("I2 = 2.0", "I2 = nan"), "parameter I2 = nan is not a finite number",
     "I2 = nan"),
    ("parameter-string", variant("I2 = 2.0", 'I2 = "2.0"'),
     "parameter I2 must be a number, got a string", "I2 ="),
    ("parameter-bool", variant("I2 = 2.0", "I2 = true"),
     "parameter I2 must be a number, got a boolean", "I2 ="),
    ("parameter-bad-name", variant("I2 = 2.0", '"I 2" = 2.0'),
     "parameter name 'I 2' is not a valid name", '"I 2" ='),
    ("duplicate-coordinates", variant('["L1", "L2", "L3"]', '["L1", "L2", "L1"]'),
     "duplicate coordinate name 'L1'", "coordinates ="),
    ("coordinate-parameter-clash", variant("I2 = 2.0", "I2 = 2.0\nL2 = 5.0"),
     "parameter 'L2' clashes with the coordinate of the same name", "L2 = 5.0"),
    ("toml-syntax", variant("I2 = 2.0", "I2 = 2.0.0"), "invalid TOML", "I2 = 2.0.0"),
    ("toml-unclosed", BASE + "\nbad = [1, 2\n", "invalid TOML", None),
    ("toml-duplicate-key", variant("I2 = 2.0", "I2 = 2.0\nI2 = 3.0"), "invalid TOML",
     "I2 = 3.0"),
]


@pytest.mark.parametrize("case_id, text, fragment, line_fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_file_raises_system_file_error(tmp_path, case_id, text, fragment, line_fragment):
    path = write(tmp_path, text)
    with pytest.raises(SystemFileError) as info:
        load_system(path)
    msg = str(info.value)
    assert fragment in msg
    assert isinstance(info.value, ValueError)
    assert "\n" not in msg
    if line_fragment is not None:
        n = line_containing(text, line_fragment)
        assert msg.startswith(f"{path}:{n}: "), msg
        assert info.value.line == n
    elif case_id != "toml-unclosed":
        assert msg.startswith(f"{path}: "), msg
        assert info.value.line is None
    assert info.value.path == str(path)


def test_toml_error_at_end_of_file_points_at_last_line(tmp_path):
    text = BASE + "\nbad = [1, 2\n"
    with pytest.raises(SystemFileError) as info:
        load_system(write(tmp_path, text))
    assert info.value.line == len(text.splitlines())
    assert "Unclosed array" in str(info.value)


def test_toml_syntax_error_reports_column(tmp_path):
    path = write(tmp_path, 'name = "x"\nalgebra = \n')
    with pytest.raises(SystemFileError, match=r":2: invalid TOML: .*\(column \d+\)"):
        load_system(path)


@pytest.mark.parametrize("case_id, text, fragment, line_fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_file_through_cli_main_exits_2(tmp_path, capsys, case_id, text, fragment,
                                           line_fragment):
    path = write(tmp_path, text)
    assert cli_main(["check", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"rpgeom: error: {path}")
    assert fragment in lines[0]
    assert "Traceback" not in err


SUBPROCESS_CASES = ["missing-name", "unknown-table", "sc-jacobi", "metric-singular",
                    "undeclared-coordinate", "parameter-inf", "toml-syntax"]


@pytest.mark.parametrize("case_id", SUBPROCESS_CASES)
def test_bad_file_through_cli_subprocess(tmp_path, case_id):
    _, text, fragment, _ = next(b for b in BAD if b[0] == case_id)
    path = write(tmp_path, text)
    for args in (["check", str(path), "--json"],
                 ["simulate", "--file", str(path), "--z0", "1,0.5,0.2", "--t-final", "1"]):
        res = run_cli(*args)
        assert res.returncode == 2, (res.stdout, res.stderr)
        assert res.stdout == ""
        lines = res.stderr.splitlines()
        assert len(lines) == 1, res.stderr
        assert fragment in lines[0]
        assert "Traceback" not in res.stderr


def test_nonexistent_file(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(SystemFileError, match=r"nope\.toml: no such file$"):
        load_system(missing)
    res = run_cli("check", str(missing))
    assert res.returncode == 2
    assert res.stderr.strip() == f"rpgeom: error: {missing}: no such file"


def test_directory_and_non_utf8(tmp_path):
    with pytest.raises(SystemFileError, match="is a directory"):
        load_system(tmp_path)
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'name = "x"\n# caf\xe9\n')
    with pytest.raises(SystemFileError, match=r"latin1\.toml:2: not valid UTF-8"):
        load_system(path)


# -- nothing in a file is executed -----------------------------------------------------

MALICIOUS = [
    "__import__('os').system('touch {marker}')",
    "__import__('os').system('touch {marker}') + L1",
    "(lambda: __import__('os').system('touch {marker}'))()",
    "L1.__class__.__base__.__subclasses__()",
    "exec(\"open('{marker}', 'w')\")",
    "eval(\"__import__('os').system('touch {marker}')\")",
    "[c for c in ().__class__.__base__.__subclasses__()]",
    "open('{marker}', 'w')",
]


@pytest.mark.parametrize("payload", MALICIOUS)
@pytest.mark.parametrize("where", ["hamiltonian", "entropy", "dissipation_scale", "casimir",
                                   "metric", "structure_constant"])
def test_malicious_expressions_are_never_executed(tmp_path, monkeypatch, payload, where):
    marker = tmp_path / "MARKER"
    expr = payload.format(marker=marker)
    toml_str = json.dumps(expr)  # a valid TOML basic string
    if where == "hamiltonian":
        text = variant('"L1**2/(2*I1) + L2**2/(2*I2) + L3**2/2"', toml_str)
    elif where == "entropy":
        text = variant('"(L1**2 + L2**2 + L3**2)/2"', toml_str)
    elif where == "dissipation_scale":
        text = variant('algebra = "so3"', f'algebra = "so3"\ndissipation_scale = {toml_str}')
    elif where == "casimir":
        text = BASE + f"\n[casimirs]\nC = {toml_str}\n"
    elif where == "metric":
        text = variant('kind = "euclidean"', f'kind = "field"\nmatrix = [[{toml_str}, 0, 0], '
                                             '[0, 1, 0], [0, 0, 1]]')
    else:
        text = variant("[2, 3, 1, 1]", f"[2, 3, 1, {toml_str}]", SC_BASE)
    path = write(tmp_path, text)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemFileError, match="not allowed|unknown name|only named functions"):
        load_system(path)
    assert not marker.exists()
    assert not (tmp_path / "MARKER").exists()


def test_malicious_file_through_cli_creates_nothing(tmp_path):
    marker = tmp_path / "MARKER"
    text = variant('"L1**2/(2*I1) + L2**2/(2*I2) + L3**2/2"',
                   json.dumps(f"__import__('os').system('touch {marker}')"))
    path = write(tmp_path, text)
    for args in (["check", str(path)], ["simulate", "--file", str(path), "--z0", "1,0.5,0.2",
                                        "--t-final", "1"]):
        res = run_cli(*args, cwd=tmp_path)
        assert res.returncode == 2
        assert "not allowed" in res.stderr
        assert len(res.stderr.splitlines()) == 1
        assert "Traceback" not in res.stderr
    assert not marker.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["system.toml"]


# -- the error type ----------------------------------------------------------------------

def test_system_file_error_pickles_and_formats():
    err = SystemFileError("a.toml", "bad thing", 3)
    assert str(err) == "a.toml:3: bad thing"
    assert str(SystemFileError("a.toml", "bad thing")) == "a.toml: bad thing"
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err) and back.line == 3 and back.problem == "bad thing"


def test_line_found_for_dotted_and_inline_keys(tmp_path):
    text = ('name = "body"\nalgebra = "so3"\ncoordinates = ["L1", "L2", "L3"]\n'
            'expressions.entropy = "L1"\n'
            'expressions.hamiltonian = "L1 + L9"\n')
    with pytest.raises(SystemFileError) as info:
        load_system(write(tmp_path, text))
    assert info.value.line == 5
    text = ('name = "body"\nalgebra = "so3"\ncoordinates = ["L1", "L2", "L3"]\n'
            'metric = { kind = "constant", matrix = [[1, 0, 0], [0, 0, 0], [0, 0, 1]] }\n'
            'expressions = { hamiltonian = "L1" }\n')
    with pytest.raises(SystemFileError, match="singular") as info:
        load_system(write(tmp_path, text, "inline.toml"))
    assert info.value.line == 4


@pytest.mark.parametrize("key, match", [
    ('"x */ int rpgeom_injected = 1; /* y"', "not a C identifier"),
    ('"c\\n#include \\"/etc/passwd\\""', "not a C identifier"),
    ('""', "empty"),
    ('"int"', "C keyword"),
    ('"H"', "reserved \\(the invariants H and S\\)"),
    ('"z"', "reserved \\(an input or output name"),
    ('"xf"', "reserved \\(an input or output name"),
    ('"Ｌ2"', "not ASCII"),
])
def test_casimir_names_that_could_reach_c_are_refused_with_their_line(tmp_path, key, match):
    text = BASE + f'\n[casimirs]\n{key} = "L1**2 + L2**2 + L3**2"\n'
    with pytest.raises(SystemFileError, match=match) as exc:
        load_system(write(tmp_path, text))
    if "\\" not in key:  # the line finder does not unescape TOML keys
        assert exc.value.line == text.splitlines().index("[casimirs]") + 2


def test_casimir_names_like_the_built_in_ones_are_accepted(tmp_path):
    text = BASE + '\n[casimirs]\n"L^2" = "L1**2 + L2**2 + L3**2"\n'
    assert list(load_system(write(tmp_path, text)).casimirs) == ["L^2"]


def test_python_api_checks_names_too():
    p = LiePoisson(algebras.get("so3"))
    L1 = p.coords[0]
    for bad, match in (({"x */ y": L1**2}, "not a C identifier"), ({"S": L1**2}, "reserved")):
        with pytest.raises(ValueError, match=match):
            MetriplecticSystem(name="body", poisson=p, metric=EuclideanMetric(3),
                               hamiltonian=L1**2, casimirs=bad)
    with pytest.raises(ValueError, match="not ASCII"):
        MetriplecticSystem(name="bödy", poisson=p, metric=EuclideanMetric(3), hamiltonian=L1**2)


def test_fifo_and_device_are_refused_without_blocking(tmp_path):
    import os

    fifo = tmp_path / "f.toml"
    os.mkfifo(fifo)
    for path in (fifo, Path("/dev/zero")):
        with pytest.raises(SystemFileError, match="not a regular file"):
            load_system(path)


def test_deeply_nested_toml_is_one_error(tmp_path):
    with pytest.raises(SystemFileError, match="nested too deeply"):
        load_system(write(tmp_path, "x = " + "[" * 100000 + "]" * 100000 + "\n"))


def test_a_hamiltonian_that_is_complex_somewhere_is_refused_naming_the_state(tmp_path, capsys):
    """L1**L2 at L1 < 0 and non-integer L2 is complex: the refusal says where and what to
    do, instead of sympy's "Cannot convert complex to float" (issue 24, defect 8)."""
    path = tmp_path / "power.toml"
    path.write_text('name = "power"\nalgebra = "so3"\ncoordinates = ["L1", "L2", "L3"]\n'
                    '[expressions]\nhamiltonian = "L1**L2**L3**L1"\n'
                    'entropy = "(L1**2 + L2**2 + L3**2)/2"\n[metric]\nkind = "euclidean"\n',
                    encoding="utf-8")
    assert cli_main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not real at the sampled state L1 = " in err[0]
    assert "declare a [domain]" in err[0] and "complex to float" not in err[0]
