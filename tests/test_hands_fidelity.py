"""Fidelity of the first-party hands against the UniDex reference URDFs (``../shared/reference``).

For every hand and side, 1,000 random in-limit configurations give the same fingertip positions as
the reference URDF (within 0.5 mm), both expressed in the frame of our root link (the hand's base
link; in the reference it hangs below an empty root). The same joint names drive both models. The
dummy-base offsets stored in ``hand.toml`` are checked against each dataset's reference URDF too (except the
``hot3d`` sides refit on the real HOT3D sample, ``hands_support.HOT3D_REFIT``).
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SHARED
from hands_support import HOT3D_REFIT, hand_side_params
from unidex_core.kinematics.numpy_fk import fk_numpy, link_poses_numpy
from unidex_core.testing.conformance import random_configurations
from unidex_core.urdf_info import read_urdf_info

pytestmark = pytest.mark.reference

REFERENCE_URDF = SHARED / "reference" / "unidex-official" / "urdf"
REFERENCE_NAME = {
    "ability": "Ability", "allegro": "Allegro", "inspire": "Inspire", "leap": "Leap",
    "oymotion": "Oymotion", "shadow": "Shadow", "wuji": "Wuji", "xhand": "Xhand",
}
# reference calibration folder -> our source id in hand.toml's retarget table
SOURCE_FOLDERS = {"default": "base", "h2o": "H2o", "hoi4d": "HOI4D", "taco": "Taco", "hot3d": "hot3d"}
TOLERANCE_M = 0.5e-3
N_CONFIGS = 1000


def _reference(spec, side, folder="base"):
    path = REFERENCE_URDF / folder / REFERENCE_NAME[spec.name] / side / "main.urdf"
    if not path.is_file():
        pytest.skip(f"reference URDF not found at {path} (needs ../shared/reference next to the repository)")
    return read_urdf_info(path)


@pytest.mark.parametrize("spec,side", hand_side_params(first_party_only=True))
def test_fingertips_match_the_reference(spec, side, record_property):
    ref = _reference(spec, side)
    ours = spec.urdf_info(side)
    tips = list(spec.side(side).fingertip_links) + [spec.wrist_link]
    q = random_configurations(spec, side, N_CONFIGS, seed=7)
    qd = {name: q[:, i] for i, name in enumerate(ours.actuated_joints)}
    assert set(qd) == set(ref.actuated_joints), "joint names differ from the reference"
    p_ours = fk_numpy(ours, qd, tips, N_CONFIGS)
    p_ref = fk_numpy(ref, qd, tips, N_CONFIGS, base=ours.root_link)
    err = np.linalg.norm(p_ours - p_ref, axis=-1)
    record_property("max_fingertip_error_m", float(err.max()))
    print(f"{spec.name}/{side}: max fingertip error {err.max() * 1000:.2e} mm over {N_CONFIGS} configurations")
    assert err.max() < TOLERANCE_M, f"max error {err.max() * 1000:.3f} mm"


@pytest.mark.parametrize("spec,side", hand_side_params(first_party_only=True))
def test_joints_and_mimic_match_the_reference(spec, side):
    ref = _reference(spec, side)
    ours = spec.urdf_info(side)
    assert ours.actuated_joints == ref.actuated_joints  # same names, same order of q
    assert ours.mimic == ref.mimic
    assert ours.limits() == ref.limits()
    # our root is the child of the reference's root fixed joint
    (root_joint,) = [j for j in ref.joints if j.parent == ref.root_link]
    assert root_joint.type == "fixed" and root_joint.child == ours.root_link


@pytest.mark.parametrize("spec,side", hand_side_params(first_party_only=True))
def test_retarget_offsets_match_the_reference_calibrations(spec, side):
    retarget = spec.side(side).retarget
    assert set(retarget) == set(SOURCE_FOLDERS)
    for source, folder in SOURCE_FOLDERS.items():
        ref = _reference(spec, side, folder)
        (root_joint,) = [j for j in ref.joints if j.parent == ref.root_link]
        if source == "hot3d" and (spec.name, side) in HOT3D_REFIT:
            # refit on the HOT3D sample (tests/test_hot3d_residuals.py checks it there): differs by design
            assert not np.allclose(retarget[source].xyz + retarget[source].rpy, root_joint.xyz + root_joint.rpy)
            continue
        np.testing.assert_allclose(retarget[source].xyz, root_joint.xyz, atol=1e-12, err_msg=source)
        np.testing.assert_allclose(retarget[source].rpy, root_joint.rpy, atol=1e-12, err_msg=source)


@pytest.mark.parametrize("spec,side", hand_side_params(first_party_only=True))
def test_default_offset_rebuilds_the_reference_chain(spec, side):
    """Our root placed by the 'default' dummy-base offset puts the wrist link where the reference has it."""
    ref = _reference(spec, side)
    T_dummy_root = spec.side(side).offset_for(None).matrix()
    ours = link_poses_numpy(spec.urdf_info(side), {}, 1)[spec.wrist_link][0]
    theirs = link_poses_numpy(ref, {}, 1)[spec.wrist_link][0]
    np.testing.assert_allclose(T_dummy_root @ ours, theirs, atol=1e-12)
