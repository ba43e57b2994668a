"""The switch between the compiled kernels and the numpy reference (rulec.runtime.jit)."""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator

import pytest

from rulec.runtime import jit

HAS_NUMBA = importlib.util.find_spec("numba") is not None


@pytest.fixture(autouse=True)
def _fresh(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    jit.compiled.cache_clear()
    monkeypatch.setattr(jit, "_warm", False)
    yield
    jit.compiled.cache_clear()


def _twice(x: float) -> float:
    return x * 2.0


def test_numpy_returns_the_function_itself(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RULEC_KERNELS", "numpy")
    assert not jit.compiled()
    assert jit.njit(_twice) is _twice


@pytest.mark.skipif(not HAS_NUMBA, reason="numba is not installed")
def test_compiled_compiles(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RULEC_KERNELS", "compiled")
    assert jit.compiled()
    f = jit.njit(_twice)
    assert f is not _twice and f(3.0) == 6.0
    assert f.py_func is _twice  # type: ignore[attr-defined]


@pytest.mark.parametrize("value", ["", "auto", " AUTO "])
def test_auto_follows_numba(monkeypatch: pytest.MonkeyPatch, value: str) -> None:
    monkeypatch.setenv("RULEC_KERNELS", value)
    assert jit.compiled() is HAS_NUMBA


def test_bad_value_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RULEC_KERNELS", "fastest")
    with pytest.raises(jit.KernelsUnavailable, match=r"'fastest'.*auto, numpy, compiled"):
        jit.compiled()


def test_compiled_without_numba_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    import builtins

    real = builtins.__import__

    def no_numba(name: str, *args: object, **kwargs: object) -> object:
        if name == "numba":
            raise ImportError("No module named 'numba'")
        return real(name, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(builtins, "__import__", no_numba)
    monkeypatch.setenv("RULEC_KERNELS", "compiled")
    with pytest.raises(jit.KernelsUnavailable, match=r"rulec\[fast\]"):
        jit.compiled()
    jit.compiled.cache_clear()
    monkeypatch.setenv("RULEC_KERNELS", "auto")
    assert not jit.compiled()  # falls back to the reference path


@pytest.mark.skipif(not HAS_NUMBA, reason="numba is not installed")
def test_auto_compiles_only_large_batches(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RULEC_KERNELS", "auto")
    assert not jit.use(jit.AUTO_ROWS - 1) and not jit.use(1)
    assert jit.use(jit.AUTO_ROWS)
    assert jit.use(1)  # numba's start-up is paid: small batches follow
    jit.compiled.cache_clear()
    monkeypatch.setenv("RULEC_KERNELS", "compiled")
    assert jit.use(1) and jit.use(0)
    jit.compiled.cache_clear()
    monkeypatch.setenv("RULEC_KERNELS", "numpy")
    assert not jit.use(10**9)
