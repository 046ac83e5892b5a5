"""The contact study's episodes (studies/contact.py): contact intervals less than CHATTER
apart are one episode, so runs whose tip chatters differently at a release compare."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "studies"))
contact = pytest.importorskip("contact")


def test_chatter_joins_into_one_episode():
    starts, ends = [0.088, 0.177, 0.24, 0.242, 0.619, 0.622], [0.14, 0.239, 0.241, 0.617, 0.621, 0.63]
    assert contact.episodes(starts, ends) == [(0.088, 0.14), (0.177, 0.63)]
    # the same run with one more off-step in the closed phase: the same episodes
    assert contact.episodes([0.088, 0.177, 0.3], [0.14, 0.297, 0.63]) == [(0.088, 0.14), (0.177, 0.63)]
    # a gap of CHATTER or more separates
    assert len(contact.episodes([0.0, 0.1 + contact.CHATTER], [0.1, 0.2])) == 2


def test_an_open_last_interval_ends_at_infinity():
    assert contact.episodes([0.1, 0.5], [0.2]) == [(0.1, 0.2), (0.5, float("inf"))]
