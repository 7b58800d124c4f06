"""Tests of rpgeom.compile.compiled: compiled erk integration, the on-disk cache, the fallback."""

from __future__ import annotations

import shutil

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
from rpgeom.compile.cache import digest_path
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
