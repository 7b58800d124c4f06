"""System files with a ``[domain]``: a start outside is refused, leaving it ends the run.

Expected values are computed by hand: for ``H = L3**2/2`` on so(3) (sign -1) the flow is
``L1' = L2 L3, L2' = -L1 L3``, so from ``(1, 0, 1)`` ``L1 = cos t`` leaves ``L1 > 0`` at
``t = pi/2``; the heavy-top start ``L = (0.1, 0, -1)``, ``Gamma = (0.5, 0, 0.5)`` has
``Gamma.L = 0.05 - 0.5 = -0.45``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from helpers import cached_system
from scipy.integrate import solve_ivp

from rpgeom.app.cli import main
from rpgeom.io.system_file import SystemFileError, load_system

LOG_TOP = """\
name = "log_top"
algebra = "heavy_top"
coordinates = ["L1", "L2", "L3", "G1", "G2", "G3"]
dissipation_scale = 4

[parameters]
I1 = 1.0
I3 = 2.0
xi = 1.0
lam = 0.1

[expressions]
hamiltonian = "(L1**2 + L2**2)/(2*I1) + L3**2/(2*I3) + xi*G3"
entropy = "lam*log(G1*L1 + G2*L2 + G3*L3)"

[casimirs]
"Gamma^2" = "G1**2 + G2**2 + G3**2"
"Gamma.L" = "G1*L1 + G2*L2 + G3*L3"

[domain]
gamma_L = { expression = "G1*L1 + G2*L2 + G3*L3", message = "Gamma.L > 0 (log entropy)" }
I1_positive = "I1"
"""

SPIN = """\
name = "spin"
algebra = "so3"
coordinates = ["L1", "L2", "L3"]

[expressions]
hamiltonian = "L3**2/2"

[domain]
L1_positive = { expression = "L1", message = "L1 > 0" }
"""

# Bianchi IV: the Casimir x2/x1 - log(-x1) of the half space x1 < 0 as the entropy.
BIANCHI_IV = """\
name = "b4"
algebra = "bianchi_IV"
coordinates = ["x1", "x2", "x3"]

[expressions]
hamiltonian = "(x1**2 + x2**2 + x3**2)/2"
entropy = "x2/x1 - log(-x1)"

[domain]
negative_x1 = { expression = "-x1", message = "x1 < 0 (S is singular at x1 = 0)" }
"""

START_OUTSIDE = [0.1, 0.0, -1.0, 0.5, 0.0, 0.5]  # Gamma.L = -0.45


def write(tmp_path: Path, text: str, name: str = "system.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_domain_table_gives_state_and_parameter_constraints(tmp_path):
    s = load_system(write(tmp_path, LOG_TOP))
    l1, l2, l3, g1, g2, g3 = s.coords
    assert [c.description for c in s.state_constraints] == ["gamma_L: Gamma.L > 0 (log entropy)"]
    assert s.state_constraints[0].expression == g1 * l1 + g2 * l2 + g3 * l3
    # a constraint in the parameters only is a parameter constraint; default message
    assert [c.description for c in s.parameter_constraints] == ["I1_positive: I1 > 0"]
    assert s.parameter_constraints[0].expression == s.parameter_symbols[0]


def test_start_outside_is_refused_like_the_registered_log_heavy_top(tmp_path, capsys):
    registered = cached_system("heavy_top", entropy="log")
    with pytest.raises(ValueError, match=r"Gamma\.L > 0.*\(got -0\.45\)"):
        registered.simulate(START_OUTSIDE, 1.0)
    path = write(tmp_path, LOG_TOP)
    s = load_system(path)
    with pytest.raises(ValueError, match=r"domain of log_top: gamma_L: Gamma\.L > 0 \(log "
                                         r"entropy\) \(got -0\.45\)"):
        s.simulate(START_OUTSIDE, 1.0)
    rc, out, err = cli(capsys, "simulate", "--file", str(path), "--z0",
                       ",".join(map(str, START_OUTSIDE)), "--t-final", "1")
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and "gamma_L: Gamma.L > 0" in err and "-0.45" in err


def test_parameter_constraint_refuses_set_values(tmp_path, capsys):
    path = write(tmp_path, LOG_TOP)
    with pytest.raises(ValueError, match="I1_positive: I1 > 0 \\(got I1 = -1\\)"):
        load_system(path).with_parameters(I1=-1.0)
    rc, _, err = cli(capsys, "simulate", "--file", str(path), "--set", "I1=-1", "--z0",
                     "0.1,0,1,0.5,0,0.5", "--t-final", "1")
    assert rc == 2 and "I1_positive" in err and err.count("\n") == 1
    # the file's own values are checked at load time
    with pytest.raises(SystemFileError, match="I1_positive"):
        load_system(write(tmp_path, LOG_TOP.replace("I1 = 1.0", "I1 = -1.0")))


@pytest.mark.parametrize("method, tol", [("cvodes", 1e-6), ("rk4", 1e-6),
                                         ("midpoint_unrolled", 1e-4)])  # 2nd order, h = 0.01
def test_leaving_the_domain_is_left_domain_at_the_first_sample_outside(tmp_path, method, tol):
    s = load_system(write(tmp_path, SPIN))
    traj = s.simulate([1.0, 0.0, 1.0], 3.0, n_out=30, method=method)
    dt = 0.1
    first_outside = math.ceil((math.pi / 2) / dt) * dt  # cos t <= 0 from pi/2 on
    assert traj.status == "left_domain"
    assert "L1_positive: L1 > 0" in traj.message
    assert f"at t = {first_outside:.6g}" in traj.message
    assert traj.t[-1] == pytest.approx(first_outside - dt)
    np.testing.assert_allclose(traj.z[:, 0], np.cos(traj.t), atol=tol)
    assert np.all(traj.z[:, 0] > 0)


def test_bianchi_iv_start_on_the_other_side_of_the_singular_line_is_refused(tmp_path, capsys):
    path = write(tmp_path, BIANCHI_IV)
    with pytest.raises(ValueError, match=r"negative_x1: x1 < 0 \(S is singular at x1 = 0\) "
                                         r"\(got -1\)"):
        load_system(path).simulate([1.0, 0.5, 0.3], 1.0, allow_indefinite=True)
    rc, _, err = cli(capsys, "simulate", "--file", str(path), "--allow-indefinite", "--z0",
                     "1,0.5,0.3", "--t-final", "5")
    assert rc == 2 and "negative_x1: x1 < 0" in err and err.count("\n") == 1


def test_bianchi_iv_run_into_the_singular_line_is_left_domain(tmp_path, capsys):
    path = write(tmp_path, BIANCHI_IV)
    s = load_system(path)
    z0 = [-1.0, 0.5, 0.3]
    # an independent integrator (scipy RK45) of the same field, stopped where x1 = -1e-3
    p = s.parameter_vector

    def near_line(_t, z):
        return z[0] + 1e-3

    near_line.terminal = True  # type: ignore[attr-defined]
    ref = solve_ivp(lambda _t, z: np.asarray(s.rhs(z, p)).ravel(), (0, 5), z0,
                    events=near_line, rtol=1e-9, atol=1e-12)
    t_line = float(ref.t_events[0][0])
    traj = s.simulate(z0, 5.0, n_out=100, allow_indefinite=True)
    assert traj.status == "left_domain", traj.message
    assert "negative_x1" in traj.message
    assert np.all(traj.z[:, 0] < 0) and np.all(np.isfinite(traj.invariants["S"]))
    assert abs(float(traj.t[-1]) - t_line) < 0.1  # stopped within two samples of the line
    with pytest.raises(SystemExit) as info:  # a run that did not complete exits 1
        main(["simulate", "--file", str(path), "--allow-indefinite", "--z0", "-1,0.5,0.3",
              "--t-final", "5", "--n-out", "100"])
    assert info.value.code == 1
    assert capsys.readouterr().out.startswith("b4: status left_domain")


@pytest.mark.parametrize("domain, match, line_key", [
    ('bad = { expression = "L1", mesage = "x" }', "unknown key 'mesage' in \\[domain.bad\\]",
     "bad ="),
    ('bad = { message = "x" }', "domain constraint 'bad' needs 'expression'", "bad ="),
    ('bad = { expression = "L1", message = 3 }', "'domain.bad.message' must be a string",
     "bad ="),
    ('bad = "2"', "involves no coordinate or parameter", "bad ="),
    ('bad = "L1 + q"', "'domain.bad': unknown name 'q'", "bad ="),
    ('"x */ y" = "L1"', "not a C identifier", '"x */ y"'),
])
def test_domain_errors_name_the_line(tmp_path, domain, match, line_key):
    text = SPIN.split("[domain]")[0] + "[domain]\n" + domain + "\n"
    with pytest.raises(SystemFileError, match=match) as info:
        load_system(write(tmp_path, text))
    assert info.value.line == text.splitlines().index(domain) + 1, line_key


def test_without_a_domain_the_crossing_is_caught_by_the_entropy_turning_nan(tmp_path):
    # the user's report: no [domain], started at x1 = -1, the run crossed x1 = 0 and said
    # "completed"; past the line log(-x1) is NaN, so the run now stops there
    s = load_system(write(tmp_path, BIANCHI_IV.split("[domain]")[0]))
    assert s.state_constraints == ()
    # CVODES steps over the line: the first sample past it has S = NaN
    traj = s.simulate([-1.0, 0.5, 0.3], 5.0, n_out=100, allow_indefinite=True,
                      method="cvodes")
    assert traj.status == "left_domain"
    assert traj.message.startswith("the invariant S is not finite (S = nan) at t = ")
    assert np.all(traj.z[:, 0] < 0) and np.all(np.isfinite(traj.invariants["S"]))
    # the default (dopri5) does not step over: its step size collapses at the singular
    # line (x1 -> 0 at t ~ 0.49), and the run stops there, never "completed"
    traj = s.simulate([-1.0, 0.5, 0.3], 5.0, n_out=100, allow_indefinite=True)
    assert traj.status == "failed" and "step size too small" in traj.message
    assert np.all(traj.z[:, 0] < 0) and -1e-3 < traj.z[-1, 0]
    assert np.all(np.isfinite(traj.invariants["S"]))


def test_domain_constraint_may_be_a_subtable(tmp_path):
    text = SPIN.replace('L1_positive = { expression = "L1", message = "L1 > 0" }',
                        '[domain.L1_positive]\nexpression = "L1"\nmessage = "L1 > 0"')
    s = load_system(write(tmp_path, text.replace("[domain]\n", "")))
    assert [c.description for c in s.state_constraints] == ["L1_positive: L1 > 0"]
    with pytest.raises(ValueError, match="L1_positive: L1 > 0 \\(got -1\\)"):
        s.check_state([-1.0, 0.0, 1.0])


def test_parameter_constraint_that_is_not_real_is_a_violation(tmp_path):
    text = SPIN.replace('hamiltonian = "L3**2/2"', 'hamiltonian = "c*L3**2/2"') + \
        'root = "sqrt(c) - 1/2"\n\n[parameters]\nc = 1.0\n'
    s = load_system(write(tmp_path, text))
    assert [c.description for c in s.parameter_constraints] == ["root: sqrt(c) - 1/2 > 0"]
    for value in (-1.0, 0.16):  # sqrt(-1) is not real; sqrt(0.16) - 1/2 = -0.1
        with pytest.raises(ValueError, match="root: sqrt\\(c\\) - 1/2 > 0"):
            s.with_parameters(c=value)
    assert s.with_parameters(c=0.36).parameters == {"c": 0.36}
