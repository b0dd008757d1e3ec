"""The on-disk copy of the built-in record set: the same records to the bit, and never a hazard."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.motions import library, record_cache


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    library._components.cache_clear()
    library._index.cache_clear()
    yield tmp_path
    library._components.cache_clear()
    library._index.cache_clear()


def test_the_copy_holds_the_package_records_to_the_bit(fresh_cache):
    assert record_cache.read_cached() is None
    direct = library.load("kobe")  # from the package; writes the copy
    path = record_cache.cache_path()
    assert path is not None and path.is_file() and path.is_relative_to(fresh_cache)
    rows, accels = library._from_package()
    cached_rows, cached_accels = record_cache.read_cached()
    assert cached_rows == rows
    for a, b in zip(accels, cached_accels, strict=True):
        np.testing.assert_array_equal(a, b)
    library._components.cache_clear()
    again = library.load("kobe")  # from the copy
    np.testing.assert_array_equal(again.accel_m_s2, direct.accel_m_s2)
    assert again.dt_s == direct.dt_s and again.metadata == direct.metadata


def test_a_damaged_copy_is_ignored_and_rewritten(fresh_cache):
    path = record_cache.cache_path()
    path.parent.mkdir(parents=True)
    path.write_bytes(b"PK\x03\x04 not a zip")
    assert record_cache.read_cached() is None
    assert library.load("kobe").name == "kobe-nis000"
    assert record_cache.read_cached() is not None


def test_a_copy_that_cannot_be_written_costs_only_time(fresh_cache):
    (fresh_cache / "shaketable").write_text("a file where the cache folder would go")
    assert library.load("kobe").name == "kobe-nis000"
    assert record_cache.read_cached() is None
