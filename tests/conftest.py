"""Shared test fixtures: the paper-case records in ../shared/motions, read by path."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED_MOTIONS = Path(__file__).resolve().parents[1].parent / "shared" / "motions"
KOBE_AT2 = SHARED_MOTIONS / "RSN1106_KOBE_KJM000.AT2"
CHALFANT_AT2 = SHARED_MOTIONS / "RSN558_CHALFANT.A_A-ZAK270.AT2"


@pytest.fixture
def kobe_at2() -> Path:
    if not KOBE_AT2.is_file():
        pytest.skip(f"shared record {KOBE_AT2} absent (a fresh clone has no ../shared)")
    return KOBE_AT2


@pytest.fixture
def chalfant_at2() -> Path:
    if not CHALFANT_AT2.is_file():
        pytest.skip(f"shared record {CHALFANT_AT2} absent (a fresh clone has no ../shared)")
    return CHALFANT_AT2
