"""A run whose invariants (H, S, Casimirs) stop being finite is never ``completed``.

The file system is e(2) (``[J, P1] = P2``, ``[J, P2] = -P1``, sign -1) with the Euclidean
metric, which is flat: the dissipation vanishes and the flow of ``H = m**2/2`` is, by hand,
``m' = 0, p1' = m p2, p2' = -m p1``; from ``(1, 1, 0)``, ``p1 = cos t``. Its entropy
``log(p1)`` (not a Casimir: the file opts in) is NaN from ``t = pi/2`` on.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rpgeom.app.cli import main
from rpgeom.dynamics.gate import AdmissibilityWarning
from rpgeom.dynamics.sample_checks import check_invariants
from rpgeom.dynamics.trajectory import Trajectory
from rpgeom.io.system_file import load_system

E2_LOG = """\
name = "e2_log"
coordinates = ["m", "p1", "p2"]
allow_non_casimir_entropy = true

[algebra]
structure_constants = [[1, 2, 3, 1], [1, 3, 2, -1]]

[expressions]
hamiltonian = "m**2/2"
entropy = "log(p1)"

[casimirs]
P = "p1**2 + p2**2"
"""


@pytest.fixture(scope="module")
def e2_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("e2") / "e2_log.toml"
    path.write_text(E2_LOG, encoding="utf-8")
    return path


# -- the rule itself (numpy only) -----------------------------------------------------

def test_check_invariants_finds_the_first_non_finite_sample_of_any_invariant():
    ts = np.linspace(0.0, 1.0, 6)
    ok = np.arange(6.0)
    assert check_invariants(ts, {"H": ok, "S": ok}) == (6, "completed", "")
    s = ok.copy()
    s[4] = np.nan
    c = ok.copy()
    c[3] = np.inf
    first, status, msg = check_invariants(ts, {"H": ok, "S": s, "C": c})
    assert (first, status) == (3, "diverged")  # the earlier of the two stops wins
    assert msg == "the invariant C diverged (C = inf) at t = 0.6"
    first, status, msg = check_invariants(ts, {"H": ok, "S": s})
    assert (first, status) == (4, "left_domain")
    assert msg.startswith("the invariant S is not finite (S = nan) at t = 0.8: the state is "
                          "outside the set where S is defined")


def test_check_invariants_is_exact_when_the_sum_overflows():
    ts = np.linspace(0.0, 1.0, 3)
    huge = np.full(3, 1e308)  # finite, but its sum is inf
    assert check_invariants(ts, {"H": huge}) == (3, "completed", "")


def test_trajectory_stops_before_the_first_non_finite_invariant():
    t = np.linspace(0.0, 0.4, 5)
    z = np.ones((5, 2))
    s = np.array([0.0, 1.0, 2.0, np.nan, 4.0])
    traj = Trajectory(t, z, ["x", "y"], {"H": np.zeros(5), "S": s}, ["H"])
    assert traj.status == "left_domain" and "t = 0.3" in traj.message
    assert traj.t.tolist() == pytest.approx([0.0, 0.1, 0.2])
    assert traj.z.shape == (3, 2) and traj.invariants["S"].tolist() == [0.0, 1.0, 2.0]
    start = Trajectory(t, z, ["x", "y"], {"H": np.full(5, np.inf), "S": s}, ["H"])
    assert start.status == "diverged" and start.t.tolist() == [0.0]  # the start alone
    assert start.message == "the invariant H diverged (H = inf) at the initial state"


# -- through a system file, Python and CLI --------------------------------------------

def test_entropy_becoming_nan_mid_run_stops_the_run(e2_log):
    s = load_system(e2_log)
    assert s.allow_non_casimir_entropy and s.dissipative_field == [0, 0, 0]
    with pytest.warns(AdmissibilityWarning):
        traj = s.simulate([1.0, 1.0, 0.0], 3.0, n_out=30)
    first_nan = math.ceil((math.pi / 2) / 0.1) * 0.1  # log(cos t) is NaN for t > pi/2
    assert traj.status == "left_domain"
    assert f"the invariant S is not finite (S = nan) at t = {first_nan:.6g}" in traj.message
    assert traj.t[-1] == pytest.approx(first_nan - 0.1)
    np.testing.assert_allclose(traj.invariants["S"], np.log(np.cos(traj.t)), atol=1e-8)
    assert all(np.all(np.isfinite(v)) for v in traj.invariants.values())


def test_a_start_where_an_invariant_is_nan_ends_at_its_first_sample(e2_log, capsys):
    s = load_system(e2_log)
    with pytest.warns(AdmissibilityWarning):
        traj = s.simulate([1.0, -1.0, 0.0], 1.0, n_out=10)  # log(-1)
    assert traj.status == "left_domain" and traj.t.tolist() == [0.0]
    assert traj.message.startswith("the invariant S is not finite (S = nan) at the initial "
                                   "state: the state is outside the set where S is defined")
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--file", str(e2_log), "--z0", "1,-1,0", "--t-final", "1",
              "--n-out", "10"])
    assert info.value.code == 1
    assert capsys.readouterr().out.startswith("e2_log: status left_domain (the invariant S "
                                              "is not finite (S = nan) at the initial state")


def test_a_casimir_that_is_nan_names_the_casimir(tmp_path):
    text = E2_LOG.replace('P = "p1**2 + p2**2"', 'root = "sqrt(p1**2 + p2**2 - 2)"').replace(
        '"log(p1)"', '"p1"')
    path = tmp_path / "root.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.warns(AdmissibilityWarning):
        traj = load_system(path).simulate([1.0, 1.0, 0.0], 1.0, n_out=10)  # |p|^2 - 2 = -1
    assert traj.status == "left_domain"
    assert traj.message.startswith("the invariant root is not finite (root = nan) at the "
                                   "initial state")


def test_cli_run_whose_entropy_turns_nan_is_not_completed(e2_log, capsys):
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--file", str(e2_log), "--z0", "1,1,0", "--t-final", "3", "--n-out",
              "30"])
    assert info.value.code == 1
    out = capsys.readouterr().out
    assert out.startswith("e2_log: status left_domain (the invariant S is not finite")
    assert "nan" not in out.split("\n", 1)[1]  # no NaN reported as a value
