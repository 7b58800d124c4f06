"""Pytest configuration for the test suite: fixtures only.

Shared plain helpers (algebra cases, metrics, independent hand computations, the
hand-built CasADi systems, cached registry systems) live in ``tests/helpers.py``; test
modules import them with ``from helpers import ...``. This file is never imported as a
module. No suite-wide fixture is needed today: the fixtures are module-local. One hook
marks the costliest cases slow (:data:`SLOW_CASES`).
"""

from __future__ import annotations

import pytest

#: Cases moved out of the README's quick run into ``.ci/run`` step 3 (``pytest -m slow``),
#: with the seconds each took in one measured quick run (fresh clone, ``-n 4``, 2 cores):
#: the costliest cases of features that keep cheaper cases in the quick run (the other
#: systems, the other bad files, the in-process CLI tests, the other doc pages).
SLOW_CASES = {
    "tests/test_codegen_differential.py::test_compiled_c_matches_casadi": 38.8,
    "tests/test_dynamics.py::test_cvodes_conserves_invariants_within_tolerance_bound[so4_top-]":
        18.2,
    "tests/test_systems.py::test_casimir_classification_by_independent_bracket[so4_top]": 12.5,
    "tests/test_laws.py::test_system_laws_at_given_states_and_parameters[so4_top]": 8.2,
    "tests/test_docs.py::test_page_examples[validation.rst-python]": 8.2,
    "tests/test_system_file.py::test_field_metric": 8.0,
    "tests/test_system_codegen.py::test_controls_in_c_equal_the_dissipative_block[so4_top]": 7.7,
    "tests/test_euler2d.py::test_cli_writes_everything": 7.3,
    "tests/test_system_file.py::test_bad_file_through_cli_subprocess[metric-singular]": 7.0,
    "tests/test_system_file.py::test_malicious_file_through_cli_creates_nothing": 6.8,
    "tests/test_system_file.py::test_bad_file_through_cli_subprocess[sc-jacobi]": 6.3,
    "tests/test_notebook.py::test_notebook_executes_and_displays_its_objects": 6.3,
    "tests/test_system_file.py::test_bad_file_through_cli_subprocess[unknown-table]": 6.2,
    "tests/test_system_codegen.py::test_rhs_in_c_equals_sympy_equations[so4_top]": 5.9,
    "tests/test_system_file.py::test_bad_file_through_cli_subprocess[missing-name]": 5.8,
    "tests/test_stability.py::test_relaxed_state_from_invariants[linear-lam0.1-L1_4.2-G1_2.8]":
        5.6,
    "tests/test_system_file.py::test_bad_file_through_cli_subprocess[undeclared-coordinate]": 5.2,
    "tests/test_curvature.py::test_fast_identity_checks_agree_with_dense_ones_when_they_fail"
    "[heavy_top]": 4.9,
    "tests/test_system_file.py::test_bad_file_through_cli_subprocess[parameter-inf]": 4.0,
}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the cases of :data:`SLOW_CASES` slow (before ``-m 'not slow'`` deselects)."""
    for item in items:
        if item.nodeid in SLOW_CASES:
            item.add_marker(pytest.mark.slow)
