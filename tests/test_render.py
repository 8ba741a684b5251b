"""Hand pictures (unidex_core.pictures, ``unidex show-hand NAME --image``)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from kinematics_support import hand_params
from unidex_core.cli import cli
from unidex_core.errors import UnknownNameError
from unidex_core.kinematics.mimic import MimicMap
from unidex_core.pictures import FINGER_COLOURS, _zbuffer, hand_picture, preview_configurations

pytest.importorskip("matplotlib")
Image = pytest.importorskip("PIL.Image")  # matplotlib depends on pillow


def _picture_stats(path):
    img = np.asarray(Image.open(path).convert("RGB"))
    flat = img.reshape(-1, 3)
    inked = (flat < 235).any(axis=1).mean()  # share of pixels that are not (near) white
    colours = len(np.unique(flat // 8, axis=0))
    return img.shape, inked, colours, flat


def _has_colour(flat, hex_colour, tol=60):
    """Some pixels near the (shaded) colour: same hue direction, any brightness between 40% and 100%."""
    rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)], float)
    for k in np.linspace(0.45, 1.0, 8):
        if (np.abs(flat - k * rgb).max(axis=1) < tol / 4).sum() > 20:
            return True
    return False


@pytest.mark.parametrize("spec", hand_params())
def test_picture_of_every_hand(spec, tmp_path):
    out = hand_picture(spec, tmp_path / f"{spec.name}.png", dpi=40)
    assert out.is_file() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (h, w, _), inked, colours, flat = _picture_stats(out)
    assert w > 450 and h > 150 * len(spec.sides)
    assert inked > 0.04, "the picture is (almost) blank"
    assert colours > 40, "too few colours for a shaded hand"
    for finger in spec.fingers:  # every finger is drawn in its own colour
        assert _has_colour(flat, FINGER_COLOURS[finger]), f"no {finger} coloured pixels"


def test_sides_and_errors(example_spec, tmp_path):
    both = hand_picture(example_spec, tmp_path / "both.png", dpi=40)
    one = hand_picture(example_spec, tmp_path / "right.png", sides=["right"], dpi=40)
    h_both = Image.open(both).size[1]
    h_one = Image.open(one).size[1]
    assert h_one < 0.7 * h_both
    with pytest.raises(UnknownNameError, match="Unknown side 'middle'"):
        hand_picture(example_spec, tmp_path / "x.png", sides=["middle"])
    with pytest.raises(Exception, match="does not exist"):
        hand_picture(example_spec, tmp_path / "no" / "such" / "x.png")


def test_a_hand_without_visuals_is_drawn_as_a_stick_figure(toy_specs, tmp_path):
    out = hand_picture(toy_specs["toy5"], tmp_path / "toy.png", dpi=40)
    _, inked, colours, flat = _picture_stats(out)
    assert inked > 0.01 and colours > 10
    assert _has_colour(flat, FINGER_COLOURS["little"])


@pytest.mark.parametrize("spec", hand_params())
def test_preview_configurations_are_in_limits_and_follow_mimic(spec):
    for side in spec.sides:
        info = spec.urdf_info(side)
        lim = info.limits()
        lo = np.array([lim[n][0] for n in info.actuated_joints])
        hi = np.array([lim[n][1] for n in info.actuated_joints])
        mm = MimicMap.from_urdf_info(info)
        q_open, q_half = preview_configurations(spec, side)
        for q in (q_open, q_half):
            assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
            np.testing.assert_allclose(mm.expand(mm.reduce(q)), q, atol=1e-12)
        ilo, ihi = mm.independent_limits(info)
        np.testing.assert_allclose(mm.reduce(q_half), (ilo + ihi) / 2)


def test_zbuffer_keeps_the_nearest_triangle():
    # two overlapping triangles; the nearer (depth 2) wins where they overlap, the other elsewhere
    tri = np.array([
        [[0, 0, 1.0], [10, 0, 1.0], [0, 10, 1.0]],
        [[2, 2, 2.0], [9, 2, 2.0], [2, 9, 2.0]],
    ])
    face = _zbuffer(tri, np.array([True, True]), 12)
    assert face[3, 3] == 1 and face[0, 0] == 0 and face[11, 11] == -1
    assert (_zbuffer(tri, np.array([True, False]), 12)[3, 3]) == 0


def test_show_hand_image_via_the_cli(unidex_registry, example_plugin, tmp_path):
    unidex_registry(example_plugin)
    out = tmp_path / "example.png"
    res = CliRunner().invoke(cli, ["show-hand", "example", "--side", "left", "--image", str(out)])
    assert res.exit_code == 0, res.output
    assert out.is_file() and Image.open(out).size[0] > 400
    res = CliRunner().invoke(cli, ["show-hand", "exampel", "--image", str(out)])
    assert res.exit_code != 0 and "Unknown hand 'exampel'" in res.output and "did you mean 'example'" in res.output


def test_modules_import_nothing_heavy():
    code = ("import sys, unidex_core.kinematics.meshes, unidex_core.pictures, "
            "unidex_core.kinematics.urdf_export, unidex_core.cli.urdf; "
            "print(sorted(m for m in ('matplotlib', 'trimesh', 'torch', 'yourdfpy') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "[]"
