"""The `rpgeom` command: through the real console script (subprocess), and in-process.

A run (``simulate --json``), the help and a refused input go through the installed console
script and ``python -m rpgeom`` (subprocesses: the entry points, the imports, the exit
status as a shell sees it). The other commands' results, the tables of refused arguments,
the help of every subcommand and the option semantics call :func:`rpgeom.app.cli.main` in
this process: the same parser, commands and error handling, without the start-up of a fresh
interpreter (~1.5 s of imports) per call. The hostile-input corpus (tests/hostile, .ci/run
step 4) sends its 434 refused inputs through the console script, and the slow docs tests
(test_docs.py) run the console examples of the docs with it. ``rpgeom reproduce`` through
the console script (its 14 figures take half a minute) is a slow test; its report is
checked in the quick run in-process (``test_reproduction_report.py``).
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import check_reproduction_report

RPGEOM = shutil.which("rpgeom")


def run(*args: str, cwd=None) -> subprocess.CompletedProcess:
    cmd = [RPGEOM, *args] if RPGEOM else [sys.executable, "-m", "rpgeom", *args]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=300)


def run_json(*args: str) -> dict:
    r = run(*args, "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def run_main(capsys, *args: str) -> tuple[int, str, str]:
    """``rpgeom ARGS`` in this process: (exit status, stdout, stderr). argparse exits with
    SystemExit (help, usage errors); the commands return their status."""
    from rpgeom.app.cli import main

    capsys.readouterr()
    try:
        code = main(list(args))
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def main_json(capsys, *args: str) -> dict:
    code, out, err = run_main(capsys, *args, "--json")
    assert code == 0, err
    return json.loads(out)


def test_console_script_is_installed():
    assert RPGEOM is not None, "pip install -e . must install the rpgeom console script"


def test_python_m_rpgeom_help():
    r = subprocess.run([sys.executable, "-m", "rpgeom", "--help"], capture_output=True,
                       text=True)
    assert r.returncode == 0 and "curvature" in r.stdout and "reproduce" in r.stdout


@pytest.mark.parametrize("sub", ["algebras", "systems", "curvature", "bracket", "simulate",
                                 "stability", "codegen", "reproduce", "check"])
def test_every_subcommand_has_help(sub, capsys):
    code, out, _ = run_main(capsys, sub, "--help")
    assert code == 0 and "usage" in out


def test_algebras_and_systems_listing(capsys):
    algs = {a["name"]: a for a in main_json(capsys, "algebras")["algebras"]}
    assert algs["heavy_top"]["dim"] == 6 and algs["so3"]["dim"] == 3
    assert "n" in algs["so"]["parameters"]
    syss = {s["name"]: s for s in main_json(capsys, "systems")["systems"]}
    assert syss["heavy_top"]["state"] == ["L1", "L2", "L3", "Gamma1", "Gamma2", "Gamma3"]
    assert syss["heavy_top"]["parameter_names"] == ["I1", "I3", "xi", "lam"]


def test_curvature_so3_json_matches_paper_values(capsys):
    d = main_json(capsys, "curvature", "so3")
    assert {"algebra", "dim", "metric", "convention", "components", "independent_components",
            "checks"} <= set(d)
    comps = {tuple(c["index"]): c["value"] for c in d["components"]}
    # the thesis: R^{ijkl} = 1/4 (d^ik d^jl - d^il d^jk), 1-based
    expected = {}
    for i in range(1, 4):
        for j in range(1, 4):
            for k in range(1, 4):
                for l in range(1, 4):
                    v = ((i == k) * (j == l) - (i == l) * (j == k))
                    if v:
                        expected[(i, j, k, l)] = "1/4" if v > 0 else "-1/4"
    assert comps == expected
    assert d["independent_components"] == 3
    assert all(c["holds"] and c["residual_norm"] == 0 for c in d["checks"].values())


def test_curvature_parametrised_algebra_and_metrics(capsys):
    d = main_json(capsys, "curvature", "so:n=4", "--metric", "diag:1,2,3,4,5,6")
    assert d["dim"] == 6 and all(c["holds"] for c in d["checks"].values())
    k = main_json(capsys, "curvature", "so3", "--metric", "killing")
    # Killing form of so3 is -2 delta: the 4-tensor scales by -2 (the connection does not change)
    comps = {tuple(c["index"]): c["value"] for c in k["components"]}
    assert comps[(1, 2, 1, 2)] == "-1/2"


def test_simulate_json_conserves_and_reports():
    d = run_json("simulate", "heavy_top", "--entropy", "linear", "--z0", "1,0,4.2,1,0,2.8",
                 "--t-final", "20")
    assert d["status"] == "completed" and len(d["final"]) == 6
    assert d["invariants"]["H"]["max_abs_drift"] < 1e-7
    assert d["invariants"]["Gamma^2"]["max_abs_drift"] < 1e-7
    assert d["entropy"]["monotone"] and d["entropy"]["final"] > d["entropy"]["initial"]
    h0 = 0.5 * (1 + 0 + 4.2**2 / 2) + 2.8
    assert math.isclose(d["invariants"]["H"]["initial"], h0, rel_tol=1e-12)


def test_simulate_writes_csv_and_plot(tmp_path, capsys):
    csv, png = tmp_path / "t.csv", tmp_path / "t.png"
    code, _, err = run_main(capsys, "simulate", "rigid_body", "--z0", "1,0.5,0.2", "--t-final",
                            "5", "--out", str(csv), "--plot", str(png), "--n-out", "50")
    assert code == 0, err
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape[0] == 51 and data[0, 1:4].tolist() == [1.0, 0.5, 0.2]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_stability_json(capsys):
    d = main_json(capsys, "stability", "heavy_top", "--entropy", "linear", "--set", "lam=1",
                  "--z0", ".5,0,5.2,.3,0,3")
    assert {"equilibrium", "eigenvalues", "classification"} <= set(d)
    assert d["classification"].startswith("asymptotically stable")
    eq = d["equilibrium"]
    # relaxed upright state: |Gamma| = Gamma3*, H(z0) = L3*^2/(2 I3) + xi Gamma3*
    g = math.sqrt(.3**2 + 3**2)
    h0 = 0.5 * (.25 + 5.2**2 / 2) + 3
    assert math.isclose(eq[5], g, rel_tol=1e-9)
    assert math.isclose(eq[2] ** 2 / 4 + eq[5], h0, rel_tol=1e-9)


def test_stability_at_a_given_equilibrium(capsys):
    d2 = main_json(capsys, "stability", "heavy_top", "--equilibrium", "0,0,5,0,0,3")
    assert len(d2["eigenvalues"]) == 6


def test_codegen_writes_the_export(tmp_path, capsys):
    d = main_json(capsys, "codegen", "heavy_top", "--out", str(tmp_path / "c"))
    assert d["system"] == "heavy_top"
    assert sorted(Path(f).name for f in d["files"]) == ["heavy_top.c", "heavy_top.h",
                                                         "manifest.json"]
    assert all(Path(f).parent == tmp_path / "c" and Path(f).stat().st_size > 0
               for f in d["files"])


def test_bracket_latex(capsys):
    code, out, _ = run_main(capsys, "bracket", "heavy_top", "--latex")
    assert code == 0 and out.count("\\begin{align}") == 2


def test_option_passes_factory_options_and_entropy_is_its_shorthand(capsys):
    common = ("--z0", "1,0,4.2,1,0,2.8", "--t-final", "2", "--n-out", "5")
    a = main_json(capsys, "simulate", "heavy_top", "--option", "entropy=log", *common)
    b = main_json(capsys, "simulate", "heavy_top", "--entropy", "log", *common)
    c = main_json(capsys, "simulate", "heavy_top", *common)
    assert a["final"] == b["final"] and a["final"] != c["final"]
    d = main_json(capsys, "simulate", "heavy_top", "--option", "entropy=log", "--option",
                  "I2=1.5", *common)
    assert d["final"] != a["final"]


@pytest.mark.parametrize("args, fragment", [
    (("simulate", "nosuch", "--z0", "1", "--t-final", "1"), "unknown system"),
    (("simulate", "heavy_topp", "--z0", "1", "--t-final", "1"), "did you mean"),
    (("simulate", "heavy_top", "--z0", "1,2", "--t-final", "1"), "has 6 entries"),
    (("simulate", "heavy_top", "--z0", "1,0,x,1,0,2", "--t-final", "1"), "numbers"),
    (("simulate", "heavy_top", "--set", "foo=1", "--z0", "1,0,4,1,0,2", "--t-final", "1"),
     "no parameter 'foo'"),
    (("simulate", "heavy_top", "--set", "I1=-1", "--z0", "1,0,4,1,0,2", "--t-final", "1"),
     "I1 > 0"),
    (("simulate", "heavy_top", "--entropy", "log", "--z0", "1,0,-4,1,0,2", "--t-final", "1"),
     "Gamma.L > 0"),
    (("simulate", "heavy_top", "--option", "entropy=cubic", "--z0", "1,0,4,1,0,2",
      "--t-final", "1"), "unknown entropy 'cubic'"),
    (("simulate", "heavy_top", "--option", "colour=red", "--z0", "1,0,4,1,0,2",
      "--t-final", "1"), "no parameter 'colour'"),
    (("simulate", "heavy_top", "--option", "entropy", "--z0", "1,0,4,1,0,2", "--t-final", "1"),
     "NAME=VALUE"),
    (("curvature", "so:n=1"), "n >= 2"),
    (("curvature", "so3", "--metric", "diag:1,0,1"), "singular"),
    (("curvature", "heisenberg", "--metric", "killing"), "not semisimple"),
])
def test_bad_arguments_exit_2_with_one_line(args, fragment, capsys):
    code, _, err = run_main(capsys, *args)
    assert code == 2
    assert "Traceback" not in err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and fragment in lines[0], err


def test_bad_arguments_through_the_console_script():
    r = run("simulate", "heavy_topp", "--z0", "1", "--t-final", "1")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "did you mean" in lines[0], r.stderr


@pytest.mark.slow  # 14 figures drawn (~30 s): CI step 3; the report's claims without the
# figures are checked in the quick run (test_reproduction_report.py, in-process)
def test_reproduce_short_run_has_every_claim(tmp_path):
    out = tmp_path / "res"
    r = run("reproduce", "--out", str(out), "--t-final", "20", "--n-out", "200",
            "--map-resolution", "8", "--json")
    assert r.returncode == 0, r.stderr
    check_reproduction_report(out, resolution=8, figures=True)


def test_map_subcommand(tmp_path, capsys):
    d = main_json(capsys, "map", "heavy_top", "--entropy", "linear", "--set", "lam=1", "--a",
                  "0.5,6,3", "--b", "0.5,4,2", "--t-final", "20", "--out", str(tmp_path))
    assert d["shape"] == [3, 2] and abs(sum(d["fractions"].values()) - 1) < 1e-12
    assert {p.rsplit(".", 1)[-1] for p in d["files"]} >= {"png", "npz", "csv"}
    code, _, err = run_main(capsys, "map", "heavy_top", "--a", "1,2", "--b", "0,1,3", "--out",
                            str(tmp_path))
    assert code == 2 and "LO,HI,N" in err


@pytest.mark.slow  # two full reproductions (~30 s): CI step 3
def test_reproduce_is_deterministic(tmp_path):
    """Two runs with the same arguments write byte-identical reports and figures."""
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        r = run("reproduce", "--out", str(out), "--t-final", "10", "--n-out", "50",
                "--map-resolution", "4", "--json")
        assert r.returncode == 0, r.stderr
        outs.append(out)
    names = sorted(p.name for p in outs[0].iterdir())
    assert names == sorted(p.name for p in outs[1].iterdir())
    for name in names:
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name


from rpgeom.app.cli import main  # noqa: E402


def _all_actions(parser):
    import argparse

    for action in parser._actions:  # noqa: SLF001 - argparse has no public walk
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            for name, sub in action.choices.items():
                for a in _all_actions(sub):
                    yield f"{name} {a[0]}", a[1]
        else:
            yield "/".join(action.option_strings) or action.dest, action


def test_every_option_has_help_and_states_its_default():
    from rpgeom.app.cli import build_parser

    for where, action in _all_actions(build_parser()):
        if where.endswith("-h/--help"):
            continue
        assert action.help, f"{where}: no help text"
        if (action.option_strings and action.default not in (None, False, "==SUPPRESS==")
                and not action.required):
            assert "default" in action.help, f"{where}: help does not state the default"


def test_version_and_one_line_usage_errors(capsys):
    from rpgeom import __version__

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and __version__ in capsys.readouterr().out
    for argv in (["simulat"], [], ["simulate", "heavy_top"], ["simulate", "heavy_top", "--z0",
                                                               "1,0,4.2,1,0,2.8", "--t-final",
                                                               "x"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        err = capsys.readouterr().err
        assert exc.value.code == 2, argv
        assert len(err.strip().splitlines()) == 1, (argv, err)


def test_negative_first_values_and_empty_fields(capsys):
    rc = main(["stability", "rigid_body", "--equilibrium", "-1,0,0", "--json"])
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["equilibrium"] == [-1.0, 0.0, 0.0]
    assert main(["stability", "rigid_body", "--equilibrium", "-1,,0"]) == 2
    assert "empty field" in capsys.readouterr().err


def test_json_is_strict_with_a_non_finite_flag(capsys):
    with pytest.raises(SystemExit) as exc:  # the run fails (exit 1), the JSON stays strict
        main(["simulate", "heavy_top", "--z0", "1e300,0,4.2,1,0,2.8", "--t-final", "1",
              "--json"])
    assert exc.value.code == 1
    out = capsys.readouterr().out
    data = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-strict JSON: {c}"))
    assert data["non_finite"] and all(p.startswith("/") for p in data["non_finite"])


@pytest.mark.parametrize("error", [TypeError("unsupported operand"), AttributeError("no .x")])
def test_a_library_bug_is_an_internal_error_not_a_refused_input(error, capsys, monkeypatch):
    from rpgeom.app import system_commands
    from rpgeom.app.cli import EXIT_INTERNAL

    def broken(args):  # a TypeError from library code is a bug, whatever the input
        raise error

    monkeypatch.setattr(system_commands, "cmd_systems", broken)
    assert main(["systems"]) == EXIT_INTERNAL == 70
    err = capsys.readouterr().err
    assert err.startswith("rpgeom: internal error (a bug in rpgeom, not a problem with your "
                          "input); please report it")
    assert "Traceback (most recent call last)" in err and str(error) in err
    assert "rpgeom: error:" not in err


def test_unknown_factory_parameters_are_refused_before_the_factory(capsys):
    # the registry's TypeError for an unknown keyword would be an internal error: the
    # command checks the names at its boundary (one line, exit 2)
    for flag in ("--set", "--option"):
        assert main(["bracket", "rigid_body", flag, "colour=1"]) == 2
        err = capsys.readouterr().err.strip()
        assert err == ("rpgeom: error: system 'rigid_body' has no parameter 'colour' "
                       "(parameters: I1, I2, I3, lam)")


def test_output_directories_are_checked_before_the_run(tmp_path, capsys):
    """A name the file system cannot hold, or a symbolic link where a result goes, is
    refused before any work and nothing is created (issue 24, defect 7)."""
    long_dir = tmp_path / "d" / ("x" * 300)
    start = time.monotonic()
    assert main(["euler2d", "--n", "4", "--t-final", "2", "--out", str(long_dir)]) == 2
    assert "has 300 bytes" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()
    linked = tmp_path / "linked"
    linked.mkdir()
    (linked / "summary.json").symlink_to(tmp_path / "elsewhere.json")
    assert main(["euler2d", "--n", "4", "--t-final", "2", "--out", str(linked)]) == 2
    assert "summary.json: is a symbolic link" in capsys.readouterr().err
    assert main(["map", "heavy_top", "--a", "0.25,8,3", "--b", "0.25,5,3", "--t-final", "2",
                 "--out", str(tmp_path / "m" / ("y" * 300))]) == 2
    assert "has 300 bytes" in capsys.readouterr().err
    assert not (tmp_path / "m").exists() and not (tmp_path / "elsewhere.json").exists()
    assert time.monotonic() - start < 20  # refused up front, not after a run


def test_a_negative_seed_is_refused_naming_the_option(capsys):
    assert main(["euler2d", "--n", "4", "--t-final", "1", "--seed=-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["rpgeom: error: --seed must be an integer from 0 to 2^63 - 1, got -1"]
