"""The limits in one place (rpgeom.core.limits): read once, scoped, refused clearly, enforced
where they are read, and documented in one table (docs/limits.rst)."""

from __future__ import annotations

import argparse
import contextvars
import dataclasses
import json
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import sympy
from threadpoolctl import threadpool_info, threadpool_limits

from rpgeom.core.limits import (
    Limits,
    LimitsError,
    environment_variable,
    limits,
    limits_from_environ,
    scoped_limits,
)

ROOT = Path(__file__).resolve().parents[1]
FIELDS = dataclasses.fields(Limits)


def _python(code: str, **env: str) -> subprocess.CompletedProcess:
    full = {k: v for k, v in os.environ.items() if not k.startswith("RPGEOM_MAX")}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**full, **env}, timeout=120)


# -- the environment, read once ----------------------------------------------------------------
def test_environment_is_not_read_at_import_but_at_first_use():
    # a bad value breaks no import: only the first check of a limit sees it
    r = _python("import rpgeom, rpgeom.app.cli, rpgeom.io.system_file, rpgeom.euler2d.evolution\n"
                "from rpgeom.core.limits import limits, LimitsError\n"
                "try:\n    limits()\nexcept LimitsError as e:\n    print('refused:', e)\n",
                RPGEOM_MAX_STEPS="lots")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ("refused: environment variable RPGEOM_MAX_STEPS='lots' is "
                                "not an integer")


def test_environment_is_read_once():
    r = _python("import json, os\nfrom rpgeom.core.limits import limits\n"
                "first = limits()\nos.environ['RPGEOM_MAX_STEPS'] = '7'\n"
                "os.environ['RPGEOM_MAX_CASIMIRS'] = 'bad'\n"
                "print(json.dumps([first.max_steps, limits().max_steps, limits() is first,"
                " limits().max_casimirs]))",
                RPGEOM_MAX_STEPS="5")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == [5, 5, True, 64]


def test_command_refuses_a_bad_environment_in_one_line():
    r = subprocess.run([sys.executable, "-m", "rpgeom", "systems"], capture_output=True,
                       text=True, env={**os.environ, "RPGEOM_MAX_SAMPLE": "10"}, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip() == ("rpgeom: error: environment variable RPGEOM_MAX_SAMPLE names no "
                                "limit; did you mean RPGEOM_MAX_SAMPLES? (see docs/limits.rst)")


@pytest.mark.parametrize(("environ", "expected"), [
    ({}, {}),
    ({"RPGEOM_MAX_STEPS": " 1_000 "}, {"max_steps": 1000}),
    ({"RPGEOM_BLAS_THREADS": "0", "RPGEOM_MAX_EULER2D_N": "2"},
     {"blas_threads": 0, "max_euler2d_n": 2}),
    ({"RPGEOM_CACHE_DIR": "/tmp/x", "RPGEOM_REQUIRE_FIRMWARE": "1", "HOME": "/"}, {}),
])
def test_limits_from_environ_reads_the_named_variables(environ, expected):
    got = limits_from_environ(environ)
    assert got == dataclasses.replace(Limits(), **expected)


@pytest.mark.parametrize(("environ", "message"), [
    ({"RPGEOM_MAX_STEPS": "abc"}, "environment variable RPGEOM_MAX_STEPS='abc' is not an integer"),
    ({"RPGEOM_MAX_STEPS": ""}, "RPGEOM_MAX_STEPS='' is not an integer"),
    ({"RPGEOM_MAX_STEPS": "1.5"}, "RPGEOM_MAX_STEPS='1.5' is not an integer"),
    ({"RPGEOM_MAX_STEPS": "0"}, "environment variable: limit max_steps (RPGEOM_MAX_STEPS) must "
                                "be an integer >= 1, got 0"),
    ({"RPGEOM_MAX_EULER2D_N": "1"}, "max_euler2d_n (RPGEOM_MAX_EULER2D_N) must be an integer "
                                    ">= 2, got 1"),
    ({"RPGEOM_BLAS_THREADS": "-1"}, "RPGEOM_BLAS_THREADS) must be an integer >= 0, got -1"),
    ({"RPGEOM_MAX_STEP": "5"}, "RPGEOM_MAX_STEP names no limit; did you mean RPGEOM_MAX_STEPS"),
    ({"RPGEOM_MAX_EVERYTHING": "5"}, "RPGEOM_MAX_EVERYTHING names no limit (see"),
])
def test_a_bad_environment_value_names_the_variable(environ, message):
    with pytest.raises(LimitsError) as exc:
        limits_from_environ(environ)
    assert message in str(exc.value)
    assert isinstance(exc.value, ValueError)  # a refused input for the command (exit 2)


# -- the dataclass ------------------------------------------------------------------------------
def test_every_field_is_documented_and_its_default_valid():
    assert len(FIELDS) == len({f.name for f in FIELDS}) >= 23
    for f in FIELDS:
        assert f.type == "int" and isinstance(f.default, int), f.name
        assert f.default >= f.metadata["minimum"] >= 0, f.name
        assert len(f.metadata["meaning"]) > 15, f.name
        assert environment_variable(f.name) == "RPGEOM_" + f.name.upper()


@pytest.mark.parametrize("value", [0, -3, True, 2.0, "5", None])
def test_limits_refuse_bad_values(value):
    with pytest.raises(LimitsError, match=r"limit max_casimirs \(RPGEOM_MAX_CASIMIRS\) must be "
                                          r"an integer >= 1"):
        Limits(max_casimirs=value)  # type: ignore[arg-type]


def test_limits_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        limits().max_steps = 3  # type: ignore[misc]


# -- scoped changes -----------------------------------------------------------------------------
def test_scoped_limits_change_and_restore():
    before = limits()
    with scoped_limits(max_steps=10, max_casimirs=2) as inside:
        assert inside is limits()
        assert (limits().max_steps, limits().max_casimirs) == (10, 2)
        assert limits().max_samples == before.max_samples
        with scoped_limits(max_steps=3):  # nested: the outer scope's other changes stay
            assert (limits().max_steps, limits().max_casimirs) == (3, 2)
        assert limits().max_steps == 10
    assert limits() == before


def test_scoped_limits_restore_on_an_exception():
    before = limits()
    with pytest.raises(RuntimeError, match="inside"):
        with scoped_limits(max_name_length=2):
            assert limits().max_name_length == 2
            raise RuntimeError("inside")
    assert limits() == before and limits().max_name_length == 64


def test_scoped_limits_refuse_unknown_names_and_bad_values():
    before = limits()
    with pytest.raises(TypeError, match="'max_step' is not a limit; did you mean 'max_steps'"):
        with scoped_limits(max_step=3):
            pass
    with pytest.raises(LimitsError, match="max_steps .* >= 1, got 0"):
        with scoped_limits(max_steps=0):
            pass
    assert limits() == before


def test_a_scope_belongs_to_its_thread():
    seen: dict[str, int] = {}

    def look(key: str) -> None:
        seen[key] = limits().max_steps

    with scoped_limits(max_steps=11):
        plain = threading.Thread(target=look, args=("plain",))
        copied = threading.Thread(target=contextvars.copy_context().run, args=(look, "copied"))
        for t in (plain, copied):
            t.start()
            t.join()
    assert seen == {"plain": Limits().max_steps, "copied": 11}


# -- each limit is enforced where it is read ----------------------------------------------------
X = sympy.Symbol("x")


@pytest.mark.parametrize(("change", "text", "message"), [
    ({"max_expression_exponent": 2}, "x**3", "exponent '3' is too large (limit 2)"),
    ({"max_expanded_terms": 3}, "(x + 1)**3", "expand to more than 3 terms"),
    ({"max_function_calls": 1}, "sin(x) + cos(x)", "2 function calls (limit 1"),
    ({"max_expression_length": 4}, "x + 1", "too long (5 characters, limit 4)"),
    ({"max_expression_digits": 2}, "123*x", "more than 2 digits"),
    ({"max_expression_nodes": 2}, "x + 1", "(3 nodes, limit 2)"),
])
def test_expression_limits_are_read_at_parse_time(change, text, message):
    from rpgeom.io.expressions import ExpressionError, parse_expression

    expected = parse_expression(text, {"x": X})  # accepted with the defaults
    with scoped_limits(**change):
        with pytest.raises(ExpressionError) as exc:
            parse_expression(text, {"x": X})
    assert message in str(exc.value)
    assert parse_expression(text, {"x": X}) == expected


def test_algebra_and_geometry_limits():
    from rpgeom import algebras
    from rpgeom.algebras.catalogue import check_number_text
    from rpgeom.geometry.metric_operator import CoordinateMetric
    from rpgeom.geometry.operator_curvature import OperatorCurvature

    with scoped_limits(max_matrix_size=3):
        assert algebras.get("su", n=3).dim == 8
        with pytest.raises(ValueError, match="max_matrix_size = 3"):
            algebras.get("su", n=4)
    with scoped_limits(max_algebra_dim=6):
        with pytest.raises(ValueError, match="dimension 7, above the limit 6"):
            algebras.parse_spec("heisenberg:m=3")
    assert algebras.parse_spec("heisenberg:m=3").dim == 7
    with scoped_limits(max_number_text=3, max_decimal_exponent=2):
        assert check_number_text("1e2", "x") == "1e2"
        with pytest.raises(ValueError, match="a number of 4 characters .limit 3"):
            check_number_text("1234", "x")
        with pytest.raises(ValueError, match="exponent 3 of '1e3' is too large .limit 2"):
            check_number_text("1e3", "x")
        assert check_number_text("1e3", "x", exact=False) == "1e3"
    rep = algebras.get("so", n=4).representation  # dimension 6
    with scoped_limits(max_cometric_dim=5):
        with pytest.raises(ValueError, match="max_cometric_dim = 5"):
            CoordinateMetric(rep, np.eye(6))
    assert CoordinateMetric(rep, np.eye(6)).g.shape == (6, 6)
    with scoped_limits(max_exact_curvature_dim=5):
        with pytest.raises(ValueError, match="max_exact_curvature_dim = 5"):
            _ = OperatorCurvature.for_matrices(rep).poisson
    assert OperatorCurvature.for_matrices(rep).poisson is not None


def test_file_and_name_limits(tmp_path):
    from rpgeom.compile.identifiers import check_name
    from rpgeom.io.system_file import SystemFileError, load_system

    text = ('name = "body"\nalgebra = "so3"\ncoordinates = ["L1", "L2", "L3"]\n'
            '[expressions]\nhamiltonian = "(L1**2 + L2**2 + L3**2)/2"\n'
            '[casimirs]\nC = "L1**2 + L2**2 + L3**2"\nD = "2*(L1**2 + L2**2 + L3**2)"\n')
    path = tmp_path / "sys.toml"
    path.write_text(text, encoding="utf-8")
    assert load_system(path).name == "body"
    with scoped_limits(max_casimirs=1):
        with pytest.raises(SystemFileError, match=r"2 Casimirs \(limit 1, RPGEOM_MAX_CASIMIRS"):
            load_system(path)
    size = len(text.encode())
    with scoped_limits(max_file_bytes=size - 1):
        with pytest.raises(SystemFileError, match=f"{size} bytes is too large .limit {size - 1}"):
            load_system(path)
    with scoped_limits(max_file_bytes=size):
        assert load_system(path).name == "body"
    with scoped_limits(max_name_length=3):
        assert check_name("abc", "state") == "abc"
        with pytest.raises(ValueError, match="has 4 characters .limit 3, RPGEOM_MAX_NAME_LENGTH"):
            check_name("abcd", "state")


def test_command_line_limits():
    from rpgeom.app.cli_support import UsageError, check_map_budget, parse_range, sample_count

    with scoped_limits(max_samples=5, max_grid_cells=4, max_steps=10):
        assert sample_count("5") == 5
        with pytest.raises(argparse.ArgumentTypeError, match="not between 2 and 5"):
            sample_count("6")
        with pytest.raises(UsageError, match=r"exceeds the grid budget \(4 cells"):
            parse_range("0,1,5", "--a")
        with pytest.raises(UsageError, match="grid of 2 x 3 cells exceeds the budget of 4"):
            check_map_budget(2, 3, 1.0, 0.5)
        with pytest.raises(UsageError, match="= 20 steps per cell exceeds the budget of 10"):
            check_map_budget(2, 2, 10.0, 0.5)
        check_map_budget(2, 2, 5.0, 0.5)


@pytest.mark.parametrize(("change", "argv", "message"), [
    ({"max_euler2d_n": 3}, ["--n", "4"], "--n must be between 2 and 3"),
    ({"max_steps": 5}, ["--n", "4", "--t-final", "1", "--dt", "0.1"],
     "= 10 steps exceeds the budget of 5 (RPGEOM_MAX_STEPS)"),
    ({"max_euler2d_work": 639}, ["--n", "4", "--t-final", "1", "--dt", "0.1"],
     "steps x N^3 = 640 exceeds the work budget 639"),
])
def test_euler2d_command_limits(change, argv, message, capsys):
    from rpgeom.app.cli import main

    with scoped_limits(**change):
        assert main(["euler2d", *argv, "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rpgeom: error: ") and message in err and len(err.splitlines()) == 1


def _blas_threads() -> int:
    counts = {p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"}
    assert len(counts) == 1, threadpool_info()
    return counts.pop()


def test_relax_refuses_too_many_steps_and_runs_with_the_blas_threads_limit():
    from rpgeom.euler2d.dissipation import curvature_field
    from rpgeom.euler2d.evolution import evolve
    from rpgeom.euler2d.initial import random_vorticity
    from rpgeom.euler2d.zeitlin import ZeitlinModel

    field, source = curvature_field(4)
    model = ZeitlinModel(4, field, scale=1.0, source=source)
    w0 = random_vorticity(4, 0, 2)
    with scoped_limits(max_steps=9):
        with pytest.raises(ValueError, match="= 10 steps exceeds the budget of 9"):
            evolve(model, w0, 1.0, 0.1)
    seen: list[int] = []
    with threadpool_limits(limits=2, user_api="blas"):
        outside = _blas_threads()  # 2 where the machine has 2 cores or more
        run = evolve(model, w0, 0.3, 0.1, progress=lambda *_: seen.append(_blas_threads()))
        # progress is reported at each record (every 10 steps and at the end): each sees 1
        assert run.steps == 3 and seen and set(seen) == {1}
        assert _blas_threads() == outside  # restored
        with scoped_limits(blas_threads=0):  # 0: BLAS as it is
            seen.clear()
            evolve(model, w0, 0.2, 0.1, progress=lambda *_: seen.append(_blas_threads()))
            assert seen and set(seen) == {outside}


# -- the one table of docs/limits.rst -----------------------------------------------------------
def _docs_rows() -> list[list[str]]:
    text = (ROOT / "docs" / "limits.rst").read_text(encoding="utf-8")
    table = text.split(".. list-table::", 1)[1]
    rows: list[list[str]] = []
    for line in table.splitlines()[1:]:
        if line.startswith("   * - "):
            rows.append([line[7:]])
        elif line.startswith("     - "):
            rows[-1].append(line[7:])
        elif line.startswith("       ") and rows:
            rows[-1][-1] += " " + line.strip()
        elif line.strip() and not line.startswith("   :"):
            break
    return [[" ".join(cell.split()) for cell in row] for row in rows]


def test_docs_table_lists_every_limit():
    rows = _docs_rows()
    assert rows[0] == ["limit", "environment variable", "default", "minimum", "what it bounds"]
    expected = [[f"``{f.name}``", f"``{environment_variable(f.name)}``", f"{f.default:,}",
                 str(f.metadata["minimum"]), f.metadata["meaning"]] for f in FIELDS]
    assert rows[1:] == expected


def test_docs_limits_page_is_in_the_toctree():
    index = (ROOT / "docs" / "index.rst").read_text(encoding="utf-8")
    assert re.search(r"^   limits$", index, flags=re.M)
