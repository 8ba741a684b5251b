"""Shared fixtures of the UniDex test suite.

Entry-point discovery is blocked for the whole session (``sys._unidex_testing``): a test that wants
the installed plugins asks for them with ``registry.build_registry(discover=True)``. Tests build
their own small hands (:func:`write_toy_hand`) or load the template's example hand from its file.
"""

from __future__ import annotations

import importlib.util
import os
import re
import sys
import types
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
EXAMPLE_PLUGIN_DIR = REPO / "plugins" / "unidex-hands-example"
EXAMPLE_PACKAGE = EXAMPLE_PLUGIN_DIR / "src" / "unidex_hands_example"
EXAMPLE_TOML = EXAMPLE_PACKAGE / "hand.toml"


def pytest_configure(config: pytest.Config) -> None:
    sys._unidex_testing = True  # type: ignore[attr-defined]  # see unidex_core.registry.discovery_blocked
    # the markers are declared in pyproject.toml; registered here too for runs with another rootdir
    config.addinivalue_line("markers", "integration: builds wheels / creates virtual environments (slow, run in CI)")
    config.addinivalue_line("markers", "reference: compares against ../shared/reference (skipped when absent)")
    config.addinivalue_line("markers", "lerobot: imports the real lerobot 0.6.x in-process (the `lerobot` extra)")


def pytest_unconfigure(config: pytest.Config) -> None:
    if hasattr(sys, "_unidex_testing"):
        del sys._unidex_testing


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    """``../shared/reference`` next to the repository; the test is skipped when it is absent."""
    ref = SHARED / "reference"
    if not ref.is_dir():
        pytest.skip(f"reference material not found at {ref} (clone the repo next to shared/ to run this test)")
    return ref


@pytest.fixture(autouse=True)
def _fresh_registry():
    """Each test starts without a process-wide registry and leaves none behind."""
    from unidex_core import registry

    previous = registry.set_registry(None)
    yield
    registry.set_registry(previous)


# --- hands made by the tests ---------------------------------------------------------------------
@pytest.fixture(scope="session")
def example_spec():
    """The template plugin's three-finger example hand, loaded from its TOML file."""
    from unidex_core.specs import load_hand_spec

    return load_hand_spec(EXAMPLE_TOML)


@pytest.fixture
def example_plugin(monkeypatch):
    """The template plugin as the registry loads it from its manifest entry point, its package folder put
    on ``sys.path`` (the template is not pip-installed)."""
    from unidex_core.registry import HandManifest

    monkeypatch.syspath_prepend(str(EXAMPLE_PACKAGE.parent))
    return HandManifest("unidex_hands_example:hand.toml", name="unidex_hands_example_under_test",
                        distribution="unidex-hands-example")


def load_module_from_file(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_FINGERS = ("thumb", "index", "middle", "ring", "little")


def _toy_urdf(robot: str, fingers, mimic: bool, extra: bool) -> str:
    """A small URDF: a palm and per finger abduction -> mcp -> pip (pip mimics mcp when ``mimic``)."""
    links = ['<link name="palm"/>']
    joints = []

    def revolute(name, parent, child, xyz, axis, lo, hi, mimic_of=None):
        links.append(f'<link name="{child}"/>')
        m = f'<mimic joint="{mimic_of}" multiplier="0.9" offset="0.05"/>' if mimic_of else ""
        joints.append(
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>'
            f'<limit lower="{lo}" upper="{hi}" effort="1" velocity="1"/>{m}</joint>'
        )

    palm = "palm"
    if extra:  # a metacarpal joint for the outer fingers (FAAS slot 25)
        revolute("metacarpal", "palm", "metacarpal_link", "0 0.03 0.02", "1 0 0", -0.1, 0.4)
    for k, f in enumerate(fingers):
        base = "metacarpal_link" if extra and f in ("ring", "little") else palm
        y = -0.03 + 0.02 * k
        parent = base
        if f == "thumb":
            revolute("thumb_cmc", parent, "thumb_cmc_link", f"0.01 {y} 0.02", "0 0 1", -0.5, 0.5)
            parent = "thumb_cmc_link"
        revolute(f"{f}_abd", parent, f"{f}_abd_link", f"0 {y} 0.08" if f != "thumb" else "0 0 0.01",
                 "1 0 0", -0.3, 0.3)
        revolute(f"{f}_mcp", f"{f}_abd_link", f"{f}_proximal", "0 0 0.005", "0 1 0", 0.0, 1.5)
        revolute(f"{f}_pip", f"{f}_proximal", f"{f}_distal", "0 0 0.04", "0 1 0", 0.0, 1.6,
                 mimic_of=f"{f}_mcp" if mimic else None)
        links.append(f'<link name="{f}_tip"/>')
        joints.append(f'<joint name="{f}_tip_joint" type="fixed"><parent link="{f}_distal"/>'
                      f'<child link="{f}_tip"/><origin xyz="0 0 0.03"/></joint>')
    return f'<?xml version="1.0"?>\n<robot name="{robot}">\n' + "\n".join(links + joints) + "\n</robot>\n"


def write_toy_hand(folder: Path, name: str = "toy5", fingers=_FINGERS, sides=("right", "left"),
                   mimic: bool = True, extra: bool = True, overrides: str = "") -> Path:
    """Write ``folder/hand.toml`` and one URDF per side; returns the TOML path.

    The left side flips the sign of the abduction slots and shifts the mcp slots by an offset, so
    that FAAS scale and offset are exercised. ``overrides`` is appended to the top-level table.
    """
    folder.mkdir(parents=True, exist_ok=True)
    lines = [
        f'name = "{name}"', f'display_name = "Toy {name}"', 'vendor = "tests"', 'license = "MIT"',
        'upstream = "written by the tests"', f"fingers = {list(fingers)!r}".replace("'", '"'),
        'wrist_link = "palm"', overrides,
    ]
    for side in sides:
        (folder / f"{side}.urdf").write_text(_toy_urdf(f"{name}_{side}", fingers, mimic, extra))
        tips = ", ".join(f'"{f}_tip"' for f in fingers)
        lines += [f"[sides.{side}]", f'urdf = "{side}.urdf"', f"fingertip_links = [{tips}]", f"[sides.{side}.faas]"]
        if extra:
            lines.append("metacarpal = { slot = 25 }")
        for f in fingers:
            b = 5 * _FINGERS.index(f)
            if f == "thumb":
                lines.append(f"thumb_cmc = {{ slot = {b} }}")
            abd_scale = -1.0 if side == "left" else 1.0
            mcp_offset = 0.1 if side == "left" else 0.0
            lines += [
                f"{f}_abd = {{ slot = {b + 1}, scale = {abd_scale} }}",
                f"{f}_mcp = {{ slot = {b + 2}, offset = {mcp_offset} }}",
                f"{f}_pip = {{ slot = {b + 3} }}",
            ]
        lines += [f"[sides.{side}.retarget]", 'default = { xyz = [0.0, 0.0, 0.0], rpy = [0.0, 0.0, 0.0] }']
    path = folder / "hand.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="session")
def toy_specs(tmp_path_factory):
    """Hands of different shapes: 5 fingers with mimic and an extra slot, 4 fingers right-only."""
    from unidex_core.specs import load_hand_spec

    root = tmp_path_factory.mktemp("toy_hands")
    five = load_hand_spec(write_toy_hand(root / "toy5"))
    four = load_hand_spec(write_toy_hand(root / "toy4", name="toy4", fingers=_FINGERS[:4], sides=("right",),
                                         mimic=False, extra=False))
    return {"toy5": five, "toy4": four}


@pytest.fixture(scope="session")
def all_specs(example_spec, toy_specs):
    return {"example": example_spec, **toy_specs}


# --- fixtures shared by several test modules -----------------------------------------------------
@pytest.fixture
def installed(monkeypatch, tmp_path):
    """Use the installed hands and sources in this test; no user calibration leaks in."""
    from convert_support import installed_registry
    from unidex_core import registry

    reg = installed_registry()
    missing = [n for n in ("shadow", "inspire") if n not in reg.hands.names()]
    missing += [n for n in ("h2o", "hoi4d", "taco", "hot3d") if n not in reg.sources.names()]
    if missing:
        pytest.skip(f"first-party plugins not installed: {', '.join(missing)} (make install)")
    monkeypatch.setenv("UNIDEX_CALIBRATION_DIR", str(tmp_path / "user-calibrations"))
    prev = registry.set_registry(reg)
    yield reg
    registry.set_registry(prev)


def _skip_or_fail(reason: str):
    if os.environ.get("UNIDEX_REQUIRE_LEROBOT") == "1":
        pytest.fail(f"{reason} (UNIDEX_REQUIRE_LEROBOT=1 makes this a failure)")
    pytest.skip(reason)


def pinned_lerobot_version() -> str | None:
    """The version the ``lerobot`` extra of pyproject.toml pins (``lerobot[...]==X``), if any."""
    text = (REPO / "pyproject.toml").read_text()
    m = re.search(r'"lerobot(?:\[[^\]]*\])?==([0-9][^";\s]*)', text)
    return m.group(1) if m else None


@pytest.fixture(scope="session")
def lerobot_modules():
    """lerobot's dataset classes, imported once; skip (or fail under UNIDEX_REQUIRE_LEROBOT=1) without it."""
    try:
        import lerobot
        from lerobot.datasets import dataset_metadata, lerobot_dataset
    except ImportError as exc:
        _skip_or_fail(f"lerobot is not importable with {sys.executable} (Python {sys.version.split()[0]}): {exc}. "
                      "It comes with `make install` (the `lerobot` extra of pyproject.toml, Python >= 3.12)")
    version = getattr(lerobot, "__version__", "?")
    pinned = pinned_lerobot_version()
    if pinned and version != pinned:
        _skip_or_fail(f"lerobot {version} is installed but pyproject.toml pins {pinned}; run `make install`")
    return types.SimpleNamespace(version=version, LeRobotDataset=lerobot_dataset.LeRobotDataset,
                                 LeRobotDatasetMetadata=dataset_metadata.LeRobotDatasetMetadata,
                                 modules=(lerobot_dataset, dataset_metadata))


@pytest.fixture
def lerobot(lerobot_modules, tmp_path, monkeypatch):
    """lerobot, offline: Hub downloads raise, the HF ``datasets`` cache lives under tmp_path."""
    import datasets
    import huggingface_hub.constants

    def no_download(*args, **kwargs):
        raise AssertionError(f"lerobot tried to download from the Hub ({args}, {kwargs}): the local dataset "
                             "was not accepted")

    for module in lerobot_modules.modules:
        if hasattr(module, "snapshot_download"):
            monkeypatch.setattr(module, "snapshot_download", no_download)
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", True)
    monkeypatch.setattr(datasets.config, "HF_HUB_OFFLINE", True, raising=False)
    monkeypatch.setattr(datasets.config, "HF_DATASETS_CACHE", tmp_path / "hf_datasets_cache")
    return lerobot_modules
