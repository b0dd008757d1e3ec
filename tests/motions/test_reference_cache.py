"""Processed references kept on disk: the same reference to the bit, a new file for anything
that changes it, and never a hazard."""

from __future__ import annotations

import os

import numpy as np
import pytest

from shaketable.motions import processing, reference_cache
from shaketable.motions.readers import GroundMotion


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    return tmp_path / "shaketable" / "references"


def _record(scale: float = 1.0, name: str = "synthetic") -> GroundMotion:
    t = np.arange(2000) * 0.01
    a = scale * (np.sin(2 * np.pi * 1.3 * t) + 0.4 * np.sin(2 * np.pi * 4.1 * t)) * np.exp(
        -((t - 8.0) / 4.0) ** 2)
    return GroundMotion(name, 0.01, a, source="a test", metadata={"station": "none", "n": 3})


def _same(a: processing.Reference, b: processing.Reference) -> None:
    for key in ("t_s", "x_m", "v_m_s", "a_m_s2"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert (a.dt_s, a.name, a.metadata) == (b.dt_s, b.name, b.metadata)


def test_a_kept_reference_is_the_processed_one_to_the_bit(cache, monkeypatch) -> None:
    gm = _record()
    direct = processing.process(gm, 1000.0, duration_s=12.0)
    first = reference_cache.processed(gm, 1000.0, duration_s=12.0)
    _same(first, direct)
    assert len(list(cache.glob("*.npz"))) == 1

    def refuse(*args, **kwargs):
        raise AssertionError("processed again")

    monkeypatch.setattr(reference_cache, "process", refuse)
    _same(reference_cache.processed(gm, 1000.0, duration_s=12.0), direct)


@pytest.mark.parametrize("change", ["samples", "name", "crop", "start", "rate"])
def test_whatever_changes_the_reference_names_another_file(cache, change: str) -> None:
    base = dict(gm=_record(), rate_hz=1000.0, start_s=0.0, duration_s=12.0)
    other = dict(base)
    if change == "samples":
        other["gm"] = _record(scale=1.0 + 1e-12)
    elif change == "name":
        other["gm"] = _record(name="another")
    elif change == "crop":
        other["duration_s"] = 11.0
    elif change == "start":
        other["start_s"] = 1.0
    else:
        other["rate_hz"] = 500.0
    assert reference_cache.key(**base) != reference_cache.key(**other)
    _same(reference_cache.processed(**other),
          processing.process(other["gm"], other["rate_hz"], start_s=other["start_s"],
                             duration_s=other["duration_s"]))


def test_an_edit_of_the_processing_code_names_another_file(cache, monkeypatch, tmp_path) -> None:
    gm = _record()
    before = reference_cache.key(gm, 1000.0, 0.0, None)
    package = tmp_path / "pkg"
    (package / "motions").mkdir(parents=True)
    for rel in reference_cache._CODE:
        (package / rel).write_bytes((reference_cache._PACKAGE / rel).read_bytes())
    monkeypatch.setattr(reference_cache, "_PACKAGE", package)
    assert reference_cache.key(gm, 1000.0, 0.0, None) == before
    (package / "motions" / "processing.py").write_text(
        (package / "motions" / "processing.py").read_text() + "\n# edited\n")
    assert reference_cache.key(gm, 1000.0, 0.0, None) != before


def test_a_damaged_file_is_processed_again_and_rewritten(cache) -> None:
    gm = _record()
    path = cache / f"{reference_cache.key(gm, 1000.0, 0.0, 12.0)}.npz"
    path.parent.mkdir(parents=True)
    path.write_bytes(b"PK\x03\x04 not a zip")
    _same(reference_cache.processed(gm, 1000.0, duration_s=12.0),
          processing.process(gm, 1000.0, duration_s=12.0))
    assert reference_cache._read(path) is not None


def test_a_cache_that_cannot_be_written_only_costs_the_processing(cache) -> None:
    # the folder's place is taken by a file: no folder can be made there, even by root
    cache.parent.mkdir(parents=True)
    cache.write_text("not a folder")
    gm = _record()
    _same(reference_cache.processed(gm, 1000.0), processing.process(gm, 1000.0))
    assert cache.read_text() == "not a folder"


def test_metadata_json_would_change_is_not_kept(cache) -> None:
    gm = GroundMotion("tuple", 0.01, _record().accel_m_s2, metadata={"corners": (0.1, 25.0)})
    ref = reference_cache.processed(gm, 1000.0)
    assert ref.metadata["record_metadata"]["corners"] == (0.1, 25.0)
    assert not list(cache.glob("*.npz"))


def test_the_folder_keeps_the_most_recent(cache, monkeypatch) -> None:
    monkeypatch.setattr(reference_cache, "KEEP", 3)
    gm = _record()
    for i in range(5):
        reference_cache.processed(gm, 1000.0, duration_s=10.0 + i)
        path = cache / f"{reference_cache.key(gm, 1000.0, 0.0, 10.0 + i)}.npz"
        os.utime(path, (1e9 + i, 1e9 + i))  # distinct ages, oldest first
    kept = {p.name for p in cache.glob("*.npz")}
    assert len(kept) == 3
    assert f"{reference_cache.key(gm, 1000.0, 0.0, 14.0)}.npz" in kept
    assert f"{reference_cache.key(gm, 1000.0, 0.0, 10.0)}.npz" not in kept
