"""Tests of rpgeom.compile.compiled: compiled erk integration, the on-disk cache, the fallback."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import (
    HEAVY_TOP_P,
    HEAVY_TOP_Z0,
    RIGID_BODY_P,
    RIGID_BODY_Z0,
    heavy_top,
    reference,
    rigid_body,
)

from rpgeom.compile import toolchain
from rpgeom.compile.cache import CacheError, digest_path
from rpgeom.compile.codegen import compile_shared
from rpgeom.compile.compiled import cache_directory, compiled_integrator

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None,
                               reason="gcc not on PATH: compiled integration needs it")
GRID = np.linspace(0.0, 20.0, 41)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    path = tmp_path / "cache"
    monkeypatch.setenv("RPGEOM_CACHE_DIR", str(path))
    return path


def files(path):
    return sorted(p.name for p in path.iterdir()) if path.exists() else []


def test_cache_directory_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("RPGEOM_CACHE_DIR", str(tmp_path / "x"))
    assert cache_directory() == tmp_path / "x"
    monkeypatch.delenv("RPGEOM_CACHE_DIR")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert cache_directory() == tmp_path / ".cache" / "rpgeom"


@needs_gcc
def test_compiled_erk_equals_uncompiled_and_is_cached(cache):
    rhs = heavy_top()["functions"]["rhs"]
    plain = compiled_integrator(rhs, grid=GRID, compile=False)
    assert not plain.compiled and plain.library is None
    first = compiled_integrator(rhs, grid=GRID)
    assert first.compiled and not first.cache_hit
    assert files(cache) == sorted([first.library.name, digest_path(first.library).name])
    stamp = first.library.stat().st_mtime_ns

    z_plain, z_first = plain(HEAVY_TOP_Z0, HEAVY_TOP_P), first(HEAVY_TOP_Z0, HEAVY_TOP_P)
    assert z_first.shape == (GRID.size, 6)
    np.testing.assert_allclose(z_first, z_plain, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(z_first[0], HEAVY_TOP_Z0)
    # Accuracy of the adaptive pair at rtol 1e-10 against a DOP853 reference.
    ref = reference(heavy_top(), HEAVY_TOP_Z0, HEAVY_TOP_P, GRID[-1])
    assert np.abs(z_first[-1] - ref).max() < 1e-7

    # A rebuilt (not the same Python object) system hits the cache: nothing compiled.
    second = compiled_integrator(heavy_top()["functions"]["rhs"], grid=GRID)
    assert second.compiled and second.cache_hit and second.library == first.library
    assert files(cache) == sorted([first.library.name, digest_path(first.library).name])
    assert first.library.stat().st_mtime_ns == stamp
    np.testing.assert_array_equal(second(HEAVY_TOP_Z0, HEAVY_TOP_P), z_first)

    # Other tolerances are other machine code: a second library.
    third = compiled_integrator(rhs, grid=GRID, rtol=1e-8)
    assert not third.cache_hit and len(files(cache)) == 4  # two libraries, two digests


@needs_gcc
def test_compiled_rk4_equals_uncompiled(cache):
    rhs = rigid_body()["functions"]["rhs"]
    plain = compiled_integrator(rhs, grid=GRID, method="rk4", step_size=0.01, compile=False)
    fast = compiled_integrator(rhs, grid=GRID, method="rk4", step_size=0.01)
    assert fast.compiled
    np.testing.assert_allclose(fast(RIGID_BODY_Z0, RIGID_BODY_P), plain(RIGID_BODY_Z0,
                               RIGID_BODY_P), rtol=1e-12, atol=1e-14)
    ref = reference(rigid_body(), RIGID_BODY_Z0, RIGID_BODY_P, GRID[-1])
    assert np.abs(fast(RIGID_BODY_Z0, RIGID_BODY_P)[-1] - ref).max() < 1e-6


@needs_gcc
def test_jit_backend_matches(cache):
    rhs = rigid_body()["functions"]["rhs"]
    jit = compiled_integrator(rhs, grid=GRID, backend="jit")
    plain = compiled_integrator(rhs, grid=GRID, compile=False)
    assert jit.compiled and not jit.cache_hit and jit.library is None
    np.testing.assert_allclose(jit(RIGID_BODY_Z0, RIGID_BODY_P), plain(RIGID_BODY_Z0,
                               RIGID_BODY_P), rtol=1e-12, atol=1e-14)
    assert files(cache) == []


@needs_gcc
def test_corrupt_cache_entry_is_rebuilt(tmp_path):
    rhs = rigid_body()["functions"]["rhs"]
    # Learn the library's name from another cache: the dynamic loader caches
    # libraries by path, so the corrupt file must be at a path not loaded yet.
    name = compiled_integrator(rhs, grid=GRID[:5], cache_dir=tmp_path / "a").library.name
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / name).write_bytes(b"not a shared library")
    again = compiled_integrator(rhs, grid=GRID[:5], cache_dir=tmp_path / "b")
    assert again.compiled and not again.cache_hit and again.library.name == name
    assert np.isfinite(again(RIGID_BODY_Z0, RIGID_BODY_P)).all()


@pytest.mark.parametrize("backend", ["cache", "jit"])
def test_falls_back_without_compiler(cache, tmp_path, monkeypatch, backend):
    empty = tmp_path / "empty-bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    assert toolchain.find_compiler(None) is None
    rhs = rigid_body()["functions"]["rhs"]
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        result = compiled_integrator(rhs, grid=GRID, backend=backend)
    assert not result.compiled and result.library is None
    plain = compiled_integrator(rhs, grid=GRID, compile=False)
    np.testing.assert_array_equal(result(RIGID_BODY_Z0, RIGID_BODY_P),
                                  plain(RIGID_BODY_Z0, RIGID_BODY_P))
    assert files(cache) == []


@needs_gcc
def test_cached_library_is_used_without_compiler(cache, tmp_path, monkeypatch):
    rhs = rigid_body()["functions"]["rhs"]
    built = compiled_integrator(rhs, grid=GRID[:3])
    monkeypatch.setenv("PATH", str(tmp_path / "nothing"))
    hit = compiled_integrator(rhs, grid=GRID[:3])
    assert hit.cache_hit and hit.compiled and hit.library == built.library


def test_invalid_arguments():
    rhs = rigid_body()["functions"]["rhs"]
    with pytest.raises(ValueError, match="IEEE"):
        compiled_integrator(rhs, grid=GRID, flags=("-O2", "-ffast-math"))
    with pytest.raises(ValueError, match="step_size"):
        compiled_integrator(rhs, grid=GRID, method="rk4")
    with pytest.raises(ValueError, match="method"):
        compiled_integrator(rhs, grid=GRID, method="cvodes")
    with pytest.raises(ValueError, match="increasing"):
        compiled_integrator(rhs, grid=[0.0, 1.0, 0.5])
    with pytest.raises(ValueError, match="backend"):
        compiled_integrator(rhs, grid=GRID, backend="llvm")
    with pytest.raises(TypeError):
        compiled_integrator(lambda z, p: z, grid=GRID)


# ------------------------------------------------------- the cache: digests, damage, paths


@pytest.fixture(scope="module")
def good_heavy_top(tmp_path_factory):
    """One intact cache entry (heavy top, erk on GRID[:9]) and its numbers, built once for
    the damage cases below (each damages its own copy)."""
    rhs = heavy_top()["functions"]["rhs"]
    good = compiled_integrator(rhs, grid=GRID[:9], cache_dir=tmp_path_factory.mktemp("a"))
    return good, good(HEAVY_TOP_Z0, HEAVY_TOP_P)


@needs_gcc
@pytest.mark.parametrize("damage", ["truncate", "flip", "no_digest"])
def test_damaged_cache_entry_is_rebuilt_with_the_same_numbers(good_heavy_top, tmp_path, damage):
    """A truncated or altered library (loading a truncated .so dies with SIGBUS) or one
    without its digest is never loaded: it is rebuilt, and gives the same numbers."""
    rhs = heavy_top()["functions"]["rhs"]
    good, expected = good_heavy_top
    digest = digest_path(good.library)
    assert digest.read_text().split() == [
        hashlib.sha256(good.library.read_bytes()).hexdigest(), good.library.name]
    # a copy at a path this process has not loaded yet (the loader caches by path)
    (tmp_path / "b").mkdir()
    lib = tmp_path / "b" / good.library.name
    lib.write_bytes(good.library.read_bytes())
    digest_path(lib).write_text(digest.read_text())
    data = lib.read_bytes()
    if damage == "truncate":
        lib.write_bytes(data[: len(data) // 2])
    elif damage == "flip":
        lib.write_bytes(data[:-1] + bytes([data[-1] ^ 0xFF]))
    else:
        digest_path(lib).unlink()
    again = compiled_integrator(rhs, grid=GRID[:9], cache_dir=tmp_path / "b")
    assert again.compiled and not again.cache_hit and again.library == lib
    assert lib.read_bytes() == good.library.read_bytes()  # the same inputs, the same bytes
    assert digest_path(lib).read_text() == digest.read_text()
    np.testing.assert_array_equal(again(HEAVY_TOP_Z0, HEAVY_TOP_P), expected)


@pytest.mark.slow  # two console-script runs and three compilations: CI step 3; the truncated
# entry is rebuilt in this process in the quick run (test_damaged_cache_entry_...[truncate])
@needs_gcc
def test_truncated_cache_does_not_kill_the_next_run(tmp_path):
    """Issue 13 item 2 as a user meets it: two CLI runs, the cached .so truncated between."""
    env = {**os.environ, "RPGEOM_CACHE_DIR": str(tmp_path / "cache")}
    cmd = [sys.executable, "-m", "rpgeom", "simulate", "heavy_top", "--method", "erk",
           "--z0", "1,0,4.2,1,0,2.8", "--t-final", "5", "--json"]
    first = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert first.returncode == 0, first.stderr
    # the integrator's library (simulate also caches its compiled invariants map)
    (lib,) = (tmp_path / "cache").glob("rpgeom_integrator_*.so")
    lib.write_bytes(lib.read_bytes()[: lib.stat().st_size // 2])
    second = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert second.returncode == 0, second.stderr
    assert json.loads(second.stdout)["final"] == json.loads(first.stdout)["final"]


def test_unusable_cache_path_is_a_one_line_error(tmp_path):
    rhs = rigid_body()["functions"]["rhs"]
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    for bad in (blocker, blocker / "sub"):
        with pytest.raises(CacheError, match=str(bad)) as err:
            compiled_integrator(rhs, grid=GRID[:3], cache_dir=bad)
        assert "\n" not in str(err.value)


@needs_gcc
def test_directory_at_the_library_path_is_a_cache_error(tmp_path):
    rhs = rigid_body()["functions"]["rhs"]
    name = compiled_integrator(rhs, grid=GRID[:4], cache_dir=tmp_path / "a").library.name
    (tmp_path / "b" / name).mkdir(parents=True)
    with pytest.raises(CacheError, match=name):
        compiled_integrator(rhs, grid=GRID[:4], cache_dir=tmp_path / "b")


@needs_gcc
@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_cache_is_a_cache_error(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(CacheError, match="cannot write"):
            compiled_integrator(rigid_body()["functions"]["rhs"], grid=GRID[:3], cache_dir=ro)
    finally:
        ro.chmod(0o700)


def test_flag_policy_is_shared():
    """One flag policy: refused in the integrators, the batches and the C export alike."""
    for flags in (("-ffast-math",), ("-O3 -Ofast",), ("-ffinite-math-only",)):
        with pytest.raises(ValueError, match="IEEE"):
            toolchain.check_flags(flags)
    with pytest.raises(ValueError, match="IEEE"):
        compile_shared([Path("x.c")], flags=["-ffast-math"])
    assert toolchain.check_flags(toolchain.DEFAULT_FLAGS) == toolchain.DEFAULT_FLAGS
