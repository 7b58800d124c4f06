"""The algebra registry: names, parameters, errors, registration, entry points, specs."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import sympy

from rpgeom import LieAlgebra
from rpgeom import algebras as alg_registry
from rpgeom.algebras import get, names, parse_spec, register
from rpgeom.core import registry as registry_module
from rpgeom.core.registry import Registry

EXPECTED_NAMES = {
    "so3",
    "su2",
    "so",
    "sl2",
    "heisenberg",
    "e2",
    "heavy_top",
    "se3",
    "bianchi_I",
    "bianchi_II",
    "bianchi_III",
    "bianchi_IV",
    "bianchi_V",
    "bianchi_VI",
    "bianchi_VII",
    "bianchi_VIII",
    "bianchi_IX",
}

DIMS = {"so3": 3, "su2": 3, "so": 3, "sl2": 3, "heisenberg": 3, "e2": 3, "heavy_top": 6, "se3": 6}


def test_names_are_sorted_and_complete():
    ns = names()
    assert ns == sorted(ns)
    assert EXPECTED_NAMES <= set(ns)


@pytest.mark.parametrize("name", sorted(EXPECTED_NAMES))
def test_every_name_builds_with_defaults(name):
    alg = get(name)
    assert isinstance(alg, LieAlgebra)
    assert alg.dim == DIMS.get(name, 3)
    assert len(alg.basis) == alg.dim


@pytest.mark.parametrize("n,dim", [(2, 1), (3, 3), (4, 6), (6, 15)])
def test_so_n_dimension(n, dim):
    assert get("so", n=n).dim == dim


@pytest.mark.parametrize("m", [1, 2, 3])
def test_heisenberg_dimension(m):
    alg = get("heisenberg", m=m)
    assert alg.dim == 2 * m + 1
    # [x_i, y_i] = z is the only bracket
    z = 2 * m
    assert alg.constants == {
        **{(i, m + i, z): 1 for i in range(m)},
        **{(m + i, i, z): -1 for i in range(m)},
    }


def test_unknown_name_suggests_close_names():
    with pytest.raises(KeyError, match="did you mean 'so3'"):
        get("so3x")
    with pytest.raises(KeyError, match="did you mean 'heavy_top'"):
        get("heavy-top")
    with pytest.raises(KeyError, match="did you mean .*'bianchi_IX'"):
        get("bianchi_XI")


def test_unknown_name_without_close_match_lists_known_names():
    with pytest.raises(KeyError) as info:
        get("qqqqqqq")
    msg = str(info.value)
    assert "did you mean" not in msg
    assert "known:" in msg and "heavy_top" in msg


def test_unknown_parameter():
    with pytest.raises(TypeError, match="has no parameter 'n'"):
        get("so3", n=3)
    with pytest.raises(TypeError, match=r"no parameter 'm' \(parameters: n\)"):
        get("so", m=3)


@pytest.mark.parametrize(
    "name,params",
    [
        ("so", {"n": 1}),
        ("so", {"n": "4"}),
        ("heisenberg", {"m": 0}),
        ("bianchi_VI", {"h": 0}),
        ("bianchi_VI", {"h": 1}),
        ("bianchi_VII", {"h": -1}),
    ],
)
def test_invalid_parameter_values(name, params):
    with pytest.raises(ValueError):
        get(name, **params)


def test_float_parameter_refused():
    with pytest.raises(TypeError, match="float"):
        get("bianchi_VI", h=0.5)


def test_duplicate_registration_refused():
    with pytest.raises(ValueError, match="'so3' is already registered"):
        register("so3", lambda: get("so3"))


def test_fresh_registry_register_get_and_errors():
    reg: Registry[int] = Registry("widget")

    def make(size: int = 2, scale: int = 1) -> int:
        """A test factory."""
        return size * scale

    reg.register("w", make)
    assert reg.names() == ["w"]
    assert "w" in reg and "v" not in reg
    assert reg.get("w") == 2 and reg.get("w", size=5, scale=3) == 15
    entry = reg.entry("w")
    assert entry.parameters == {"size": 2, "scale": 1}
    assert entry.description == "A test factory."
    with pytest.raises(ValueError, match="already registered"):
        reg.register("w", make)
    with pytest.raises(ValueError, match="non-empty"):
        reg.register("", make)
    with pytest.raises(TypeError, match="not callable"):
        reg.register("x", 3)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="widget 'w' has no parameter 'colour'"):
        reg.get("w", colour=1)
    with pytest.raises(KeyError, match="unknown widget 'ww'; did you mean 'w'"):
        reg.get("ww")


def test_factory_taking_kwargs_accepts_any_parameter():
    reg: Registry[dict] = Registry("thing")
    reg.register("t", lambda **kw: kw)
    assert reg.get("t", anything=1) == {"anything": 1}


def test_entry_points_are_loaded_lazily(monkeypatch):
    calls = []

    def fake_entry_points(group):
        calls.append(group)
        return [
            SimpleNamespace(name="plugged", load=lambda: lambda: 42),
            SimpleNamespace(name="w", load=lambda: lambda: -1),
        ]

    monkeypatch.setattr(registry_module.metadata, "entry_points", fake_entry_points)
    reg: Registry[int] = Registry("widget", entry_point_group="my.group")
    reg.register("w", lambda: 1)
    assert calls == []  # nothing loaded at construction or registration
    assert reg.get("plugged") == 42
    assert reg.get("w") == 1  # a registered name is not overridden by an entry point
    reg.names()
    assert calls == ["my.group"]  # loaded once


def test_entries_describe_parameters():
    entries = {e.name: e for e in alg_registry.entries()}
    assert entries["so"].parameters == {"n": 3}
    assert entries["heisenberg"].parameters == {"m": 1}
    assert entries["so3"].parameters == {}
    assert entries["bianchi_VI"].parameters == {"h": -1}


def test_parse_spec():
    assert parse_spec("so:n=4").constants == get("so", n=4).constants
    assert parse_spec("so3").constants == get("so3").constants
    alg = parse_spec("bianchi_VI:h=1/2")
    assert alg.constants[(1, 2, 1)] == sympy.Rational(1, 2)
    assert parse_spec(" heisenberg : m = 2 ").dim == 5
    with pytest.raises(ValueError, match="key=value"):
        parse_spec("so:n")
    with pytest.raises(KeyError, match="did you mean"):
        parse_spec("s03:n=3")
