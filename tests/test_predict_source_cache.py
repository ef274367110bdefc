"""fgcore.predict.source_cache: the prepared source read back exactly, keyed by bytes, settings and code."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from fgcore.predict import source_cache


@dataclass
class _Source:
    centres: np.ndarray
    T: np.ndarray
    width: np.ndarray
    other: str = "loaded"


def _arrays(rng):
    return dict(centres=rng.normal(size=(5, 3)), T=rng.normal(size=(7, 4, 4)), width=rng.uniform(size=7).astype(np.float32))


def _counting(want):
    """(compute, calls): ``compute()`` returns a source of ``want`` and appends to ``calls``."""
    calls = []

    def compute():
        calls.append(1)
        return _Source(**want)

    return compute, calls


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FUNCGRASP_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_second_call_reads_the_stored_arrays_bit_for_bit(cache):
    want = _arrays(np.random.default_rng(0))
    compute, calls = _counting(want)
    prepared = source_cache.cached_source("k1")
    first = prepared(compute, lambda **a: _Source(**a, other="assembled"))
    second = prepared(compute, lambda **a: _Source(**a, other="assembled"))
    assert len(calls) == 1 and first.other == "loaded" and second.other == "assembled"
    for k in source_cache.FIELDS:
        got = getattr(second, k)
        assert got.dtype == want[k].dtype and got.shape == want[k].shape and np.array_equal(got, want[k])
    assert source_cache.entry_path("k1").is_file()


def test_a_corrupt_entry_is_prepared_again(cache):
    want = _arrays(np.random.default_rng(1))
    compute, calls = _counting(want)
    prepared = source_cache.cached_source("k2")
    prepared(compute, lambda **a: _Source(**a))
    path = source_cache.entry_path("k2")
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    again = prepared(compute, lambda **a: _Source(**a))
    assert len(calls) == 2 and np.array_equal(again.T, want["T"])
    assert prepared(compute, lambda **a: _Source(**a)).T.tobytes() == want["T"].tobytes() and len(calls) == 2  # rewritten


def test_key_follows_file_bytes_settings_and_code(tmp_path, monkeypatch):
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    a.write_bytes(b"weights")
    b.write_bytes(b"mesh")
    k = source_cache.source_key({"nsgf": a, "mesh": b}, "mug", {"x": 1})
    assert k == source_cache.source_key({"mesh": b, "nsgf": a}, "mug", {"x": 1})  # order of the mapping: same key
    assert k != source_cache.source_key({"nsgf": a, "mesh": b}, "mug", {"x": 2})
    assert k != source_cache.source_key({"nsgf": a, "mesh": b}, "bowl", {"x": 1})
    b.write_bytes(b"mesh!")
    assert k != source_cache.source_key({"nsgf": a, "mesh": b}, "mug", {"x": 1})
    b.write_bytes(b"mesh")
    monkeypatch.setattr(source_cache, "_CODE", "another version of fgcore")
    assert k != source_cache.source_key({"nsgf": a, "mesh": b}, "mug", {"x": 1})
