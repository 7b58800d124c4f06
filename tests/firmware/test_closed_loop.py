r"""The closed-loop example on the emulated board: examples/closed_loop.

The firmware runs, from the SysTick interrupt at 50 Hz of the board's virtual clock, the
rigid body's dissipative bracket term as a control torque (controller export, lam = 0.5)
against the conservative plant's implicit-midpoint step (plant export, lam = 0), and
logs the state every 100 steps with the instruction count of that control step.

Convergence criterion: the angle between L and the axis of largest inertia e3,
:math:`\theta = \sqrt{L_1^2 + L_2^2} / |L|`, starts near 1 and after 2000 steps is within
twice what the same discrete loop reaches in double precision on the host, plus a
rounding floor of 64 unit roundoffs (at the equilibrium, single precision cannot resolve
less). The per-step instruction counts must agree with the task timed on the
free-running clock within one SysTick tick (40 instructions).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys

import numpy as np
import pytest
from firmware_build import EXAMPLES, MISSING, floats, run

import rpgeom
from rpgeom.compile.target import bake_parameters

if MISSING and os.environ.get("RPGEOM_REQUIRE_FIRMWARE") == "1":
    raise RuntimeError(f"RPGEOM_REQUIRE_FIRMWARE=1 but {', '.join(MISSING)} not on PATH")
pytestmark = pytest.mark.skipif(bool(MISSING), reason=f"{', '.join(MISSING)} not installed")

LOOP = EXAMPLES / "closed_loop"
N_STEPS, DT, U32 = 2000, np.float32(1 / 50), 2.0 ** -24
TICK = 40  # instructions per SysTick tick: 1 GHz instruction clock / 25 MHz SysTick


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    root = tmp_path_factory.mktemp("closed_loop")
    gen, build = root / "gen", root / "build"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(EXAMPLES.parent), str(EXAMPLES.parent / "systems"),
         os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, str(LOOP / "export.py"), str(gen)], capture_output=True,
                       text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    make = subprocess.run(["make", "-C", str(LOOP), f"GEN={gen}", f"BUILD={build}"],
                          capture_output=True, text=True, timeout=300)
    assert make.returncode == 0, make.stdout + make.stderr
    return run(build / "firmware.elf")


def _angle(L):
    return float(np.hypot(L[0], L[1]) / np.linalg.norm(L))


def host_loop(L0, n):
    """The firmware's loop in double: torque held over the period, then one plant step."""
    plant = rpgeom.systems.get("rigid_body", lam=0.0)
    ctrl = rpgeom.systems.get("rigid_body", lam=0.5)
    step = bake_parameters(plant.step_functions()["step_midpoint"],
                           {"p": plant.parameter_vector})
    torque = bake_parameters(ctrl.dissipative_field_function, {"p": ctrl.parameter_vector})
    L, dt = np.array(L0, dtype=float), float(DT)
    for _ in range(n):
        tau = np.asarray(torque(L, 0)).ravel()
        L = np.asarray(step(L, 0, dt)[0]).ravel() + dt * tau
    return L


def test_the_loop_converges_to_the_major_axis(loop):
    assert re.search(r"^missed deadlines 0$", loop, re.M)
    assert re.search(r"^unconverged steps 0$", loop, re.M)
    states = {int(m.group(1)): floats(m.group(2)) for m in re.finditer(
        r"^step (\d+)((?: 0x[0-9a-f]+){3}) instructions \d+$", loop, re.M)}
    assert sorted(states) == list(range(0, N_STEPS + 1, 100))
    theta0, theta = _angle(states[0]), _angle(states[N_STEPS])
    reference = _angle(host_loop(states[0], N_STEPS))
    assert theta0 > 0.9
    assert theta <= 2 * reference + 64 * U32, (theta, reference)
    assert reference < 1e-3 * theta0  # the criterion is convergence, not a loose bound
    # the energy is (nearly) kept: the torque is the metriplectic term that keeps H
    energy = [float(np.sum(s ** 2 / [1, 2, 3]) / 2) for s in (states[0], states[N_STEPS])]
    assert abs(energy[1] - energy[0]) <= 1e-3 * energy[0]


def test_per_step_instruction_counts(loop):
    timed = int(re.search(r"^control step instructions \(16 calls, free-running clock\) (\d+)$",
                          loop, re.M).group(1))
    counts = [int(c) for c in re.findall(r"^step [1-9]\d* (?:0x[0-9a-f]+ ){3}instructions (\d+)$",
                                         loop, re.M)]
    worst = int(re.search(r"^worst instructions per control step (\d+)$", loop, re.M).group(1))
    assert len(counts) == N_STEPS // 100
    assert all(abs(c - timed) <= TICK for c in counts), (timed, counts)
    assert abs(worst - timed) <= TICK
    assert 0 < timed < 25_000_000 // 50 * TICK  # far inside the 20 ms period
