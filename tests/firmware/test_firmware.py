r"""The exported C on a microcontroller: build the Cortex-M4F firmware, run it in QEMU.

``examples/cortex_m4`` runs the heavy-top torque controller and the implicit-midpoint step
in a loop on QEMU's MPS2 AN386 board (Cortex-M4 with FPU), from the export
``rpgeom codegen heavy_top --target cortex-m4f`` (single precision, parameters baked in).
The firmware logs the exact bit patterns of the inputs and outputs of every 40th call;
each logged call is re-evaluated here in double precision on the same (float) inputs and
must agree within ``2 * bound + n_instructions * 2**-149``, with ``bound`` the running
first-order error bound of the baked function's own instruction list
(:mod:`rpgeom.compile.float_error`; factor 2 for the neglected second-order terms).

Also checked: the object has no double-precision helper (``__aeabi_d*``) and no
allocation symbol; the controller fits 2 KB of code and 256 bytes of stack; every
registered system's export compiles for the target with its stated flags.

Needs Debian's ``gcc-arm-none-eabi``, ``libnewlib-arm-none-eabi`` and ``qemu-system-arm``
(``.ci/run`` installs them). Without them the tests skip with that reason, unless
``RPGEOM_REQUIRE_FIRMWARE=1`` (set by CI), where a missing tool is a failure.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rpgeom
from rpgeom.compile.float_error import running_error_bound
from rpgeom.compile.target import TARGETS, bake_parameters

EXAMPLE = Path(__file__).resolve().parent.parent.parent / "examples" / "cortex_m4"
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "qemu-system-arm", "make")
MISSING = [t for t in TOOLS if shutil.which(t) is None]
if MISSING and os.environ.get("RPGEOM_REQUIRE_FIRMWARE") == "1":
    raise RuntimeError(f"RPGEOM_REQUIRE_FIRMWARE=1 but {', '.join(MISSING)} not on PATH")
pytestmark = pytest.mark.skipif(
    bool(MISSING), reason=f"{', '.join(MISSING)} not installed (apt-get install "
    "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)")

N_STEPS = 400
TIMEOUT_S = 60
UNDERFLOW = 2.0 ** -149
SAFETY = 2.0
U32 = 2.0 ** -24


def rpgeom_cli(*args: str) -> subprocess.CompletedProcess:
    exe = shutil.which("rpgeom")
    cmd = [exe, *args] if exe else [sys.executable, "-m", "rpgeom", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def firmware(tmp_path_factory):
    """Export, build and run the firmware once; the run's text output and the build dir."""
    root = tmp_path_factory.mktemp("firmware")
    gen, build = root / "gen", root / "build"
    r = rpgeom_cli("codegen", "heavy_top", "--target", "cortex-m4f", "--out", str(gen))
    assert r.returncode == 0, r.stderr
    make = subprocess.run(["make", "-C", str(EXAMPLE), f"GEN={gen}", f"BUILD={build}"],
                          capture_output=True, text=True, timeout=300)
    assert make.returncode == 0, make.stdout + make.stderr
    run = subprocess.run(
        ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config",
         "enable=on,target=native", "-kernel", str(build / "firmware.elf")],
        capture_output=True, text=True, timeout=TIMEOUT_S)
    # QEMU writes what the guest prints through semihosting (target=native) to its
    # stderr when that is not a terminal, so the guest's output is both streams.
    return {"rc": run.returncode, "out": run.stdout + run.stderr, "err": run.stderr,
            "gen": gen, "build": build}


def _floats(hexes: str) -> np.ndarray:
    return np.array([struct.unpack("<f", struct.pack("<I", int(h, 16)))[0]
                     for h in hexes.split()], dtype=float)


def _calls(out: str) -> list[tuple[str, np.ndarray, np.ndarray]]:
    calls = []
    for m in re.finditer(r"^call (\w+) in ([0-9a-fx ]+) \| out ([0-9a-fx ]+)$", out, re.M):
        calls.append((m.group(1), _floats(m.group(2)), _floats(m.group(3))))
    return calls


def _baked_functions():
    top = rpgeom.systems.get("heavy_top")
    funs = top.export_functions()
    return {k: bake_parameters(f, {"p": top.parameter_vector}) for k, f in funs.items()}


def _split_inputs(fun, flat: np.ndarray) -> list[np.ndarray]:
    args, k = [], 0
    for i in range(fun.n_in()):
        n = fun.nnz_in(i)
        args.append(flat[k:k + n])
        k += n
    assert k == flat.size, f"{fun.name()}: logged {flat.size} inputs, function takes {k}"
    return args


def test_firmware_runs_and_reports(firmware):
    assert firmware["rc"] == 0, firmware["out"] + firmware["err"]
    out = firmware["out"]
    assert "status ok" in out
    assert re.search(rf"^steps {N_STEPS}$", out, re.M)
    drift = float(re.search(r"^relative energy drift 0x[0-9a-f]+ (\S+)$", out, re.M).group(1))
    # H is quadratic, so the implicit midpoint rule conserves it up to the Newton
    # truncation (negligible) and rounding: each stored float state moves H by at most
    # about 4u|H|, so N steps stay within N * 4u even if every rounding added up.
    assert abs(drift) <= N_STEPS * 4 * U32


def test_every_logged_call_within_the_single_precision_bound(firmware):
    baked = _baked_functions()
    calls = _calls(firmware["out"])
    names = {name for name, _, _ in calls}
    assert names == {"invariants", "torque", "step_midpoint"}, names
    assert len(calls) >= 2 * (N_STEPS // 40) + 2
    for name, ins, outs in calls:
        fun = baked[name]
        values, bounds = running_error_bound(fun, _split_inputs(fun, ins))
        value, bound = np.concatenate(values), np.concatenate(bounds)
        n = outs.size
        assert np.all(np.isfinite(outs))
        tol = SAFETY * bound[:n] + fun.n_instructions() * UNDERFLOW
        worst = np.max(np.abs(outs - value[:n]) - tol)
        assert worst <= 0, f"{name}: firmware outside the float bound by {worst:g}"


def _symbols(elf: Path) -> list[tuple[int, str]]:
    nm = subprocess.run(["arm-none-eabi-nm", "-S", "--size-sort", str(elf)],
                        capture_output=True, text=True, check=True).stdout
    return [(int(p[1], 16), p[3]) for p in (line.split() for line in nm.splitlines())
            if len(p) == 4]


def test_no_double_precision_and_no_allocation(firmware):
    names = [name for _, name in _symbols(firmware["build"] / "firmware.elf")]
    assert not [n for n in names if n.startswith("__aeabi_d")], names
    assert not {"malloc", "free", "calloc", "realloc", "_sbrk", "_malloc_r"} & set(names)


def test_controller_code_size_and_stack(firmware):
    sizes = dict((name, size) for size, name in _symbols(firmware["build"] / "firmware.elf"))
    stack = {}
    for su in firmware["build"].glob("*.su"):
        for line in su.read_text().splitlines():
            where, nbytes, _kind = line.split("\t")
            stack[where.rsplit(":", 1)[-1]] = int(nbytes)
    assert sizes["heavy_top_torque"] <= 2048
    assert stack["heavy_top_torque"] <= 256
    assert "heavy_top_step_midpoint" in sizes and "heavy_top_step_midpoint" in stack


@pytest.mark.parametrize("name", rpgeom.systems.names())
def test_every_system_exports_cleanly_for_the_target(name, tmp_path):
    target = TARGETS["cortex-m4f"]
    r = rpgeom_cli("codegen", name, "--target", target.name, "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    (c_file,) = tmp_path.glob("*.c")
    obj = tmp_path / "out.o"
    cc = subprocess.run([target.compiler, *target.cflags, "-c", str(c_file), "-o", str(obj)],
                        capture_output=True, text=True)
    assert cc.returncode == 0, cc.stderr
    names = [n for _, n in _symbols(obj)]
    assert not [n for n in names if n.startswith("__aeabi_d")]
    undefined = subprocess.run(["arm-none-eabi-nm", "-u", str(obj)], capture_output=True,
                               text=True, check=True).stdout.split()
    assert not {"malloc", "free", "calloc", "realloc"} & set(undefined)
