"""This plugin's own tests: its manifest registers through its entry point and the hand passes
UniDex's conformance kit (``unidex_core.testing``). Run ``pytest`` in this folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from unidex_core.testing import check_hand, manifest_plugins

PROJECT = Path(__file__).resolve().parents[1]


@pytest.fixture
def registry(unidex_registry, monkeypatch):
    """A registry of this project's hand manifests, read as an installed copy would be."""
    monkeypatch.syspath_prepend(str(PROJECT / "src"))  # the package, installed or not
    return unidex_registry(*manifest_plugins(PROJECT / "pyproject.toml"))


def test_the_manifest_registers_the_hand(registry):
    assert registry.failures == []
    assert registry.hands.names() == ["example"]
    assert registry.hands.get("example").distribution == "unidex-hands-example"


def test_the_hand_conforms(registry):
    report = check_hand(registry.hands.get("example"))
    assert sorted(report["sides"]) == ["left", "right"]


def test_the_fingertips_are_reached_by_forward_kinematics(registry):
    pytest.importorskip("pytorch_kinematics", reason="the kinematics extra of unidex-core")
    check_hand(registry.hands.get("example"), n_samples=8, kinematics=True)
