"""Conformance of every installed hand plugin, each side: spec vs URDF, FAAS map, mimic, DoF, handedness.

"Which finger is the index" is decided by where the finger sits on the palm (SPEC section 3): the tests
measure it with the numpy FK at the open pose instead of trusting names.
"""

from __future__ import annotations

import numpy as np
import pytest

from hands_support import (
    FIRST_PARTY_DOF,
    finger_chain,
    hand_params,
    hand_side_params,
    link_positions,
    open_pose,
    registry,
)
from unidex_core import faas
from unidex_core.faas import EXTRA_SLOTS, FINGER_BASE, RESERVED_SLOTS, SLOTS_PER_HAND
from unidex_core.testing import check_hand
from unidex_core.testing.conformance import random_configurations


def test_the_eight_first_party_hands_are_registered():
    reg = registry()
    missing = sorted(set(FIRST_PARTY_DOF) - set(reg.hands.names()))
    assert not missing, f"hand plugins not installed or failing: {missing}; failures: {reg.failures}"
    ours = [f for f in reg.failures if (f.distribution or "").startswith("unidex-hands-")]
    assert not ours, ours
    for name in FIRST_PARTY_DOF:
        assert reg.hands.get(name).distribution == f"unidex-hands-{name}"


@pytest.mark.parametrize("spec", hand_params())
def test_check_hand_passes(spec):
    report = check_hand(spec)
    assert set(report["sides"]) == set(spec.sides)


@pytest.mark.parametrize("spec,side", hand_side_params())
def test_declared_links_and_joints_exist(spec, side):
    info = spec.urdf_info(side)
    hs = spec.side(side)
    for link in (*hs.fingertip_links, spec.wrist_link):
        assert link in info.links, f"{spec.name}/{side}: link {link} not in {hs.urdf}"
    assert set(hs.faas) <= set(info.actuated_joints)
    assert len(set(hs.fingertip_links)) == len(hs.fingertip_links)
    assert "default" in hs.retarget


@pytest.mark.parametrize("spec,side", hand_side_params())
def test_faas_map_covers_every_actuated_joint_once(spec, side):
    info = spec.urdf_info(side)
    hs = spec.side(side)
    assert sorted(hs.faas) == sorted(info.actuated_joints)
    slots = [fj.slot for fj in hs.faas.values()]
    assert len(set(slots)) == len(slots), "two joints share a slot"
    assert not set(slots) & set(RESERVED_SLOTS)
    assert all(0 <= s < SLOTS_PER_HAND for s in slots)
    fm = faas.faas_map(spec, side)
    assert fm.mask.sum() == len(info.actuated_joints)


@pytest.mark.parametrize("spec,side", hand_side_params())
def test_faas_blocks_follow_the_fingertips(spec, side):
    """Each joint on the chain to the k-th fingertip sits in finger k's block (or an extra slot)."""
    hs = spec.side(side)
    for finger, tip in zip(spec.fingers, hs.fingertip_links, strict=True):
        block = set(range(FINGER_BASE[finger], FINGER_BASE[finger] + 5))
        chain = finger_chain(spec, side, tip)
        assert chain, f"{tip} hangs off no movable joint"
        for joint in chain:
            slot = hs.faas[joint].slot
            assert slot in block or slot in EXTRA_SLOTS, (
                f"{spec.name}/{side}: {joint} drives {tip} ({finger}) but sits in slot {slot}, outside {sorted(block)}"
            )


@pytest.mark.parametrize("spec,side", hand_side_params())
def test_mimic_holds(spec, side):
    fm = faas.faas_map(spec, side)
    info = spec.urdf_info(side)
    assert len(fm.mimic) == len(info.mimic)
    q = random_configurations(spec, side, 64)
    for j, m, mult, off in fm.mimic:
        np.testing.assert_allclose(q[:, j], mult * q[:, m] + off, atol=1e-12)
    # a FAAS vector from any source (here: noise) decodes to a configuration that obeys every mimic
    rng = np.random.default_rng(3)
    vec = rng.normal(size=(16, faas.DIM))
    qd, _ = faas.decode(spec, vec, sides=[side])[side]
    for j, m, mult, off in fm.mimic:
        np.testing.assert_allclose(qd[:, j], mult * qd[:, m] + off, atol=1e-12)


@pytest.mark.parametrize("spec", hand_params(first_party_only=True))
def test_dof_counts_match_the_spec(spec):
    joints, active = FIRST_PARTY_DOF[spec.name]
    assert set(spec.sides) == {"left", "right"}
    for side in spec.sides:
        info = spec.urdf_info(side)
        assert (len(info.actuated_joints), len(info.independent_joints)) == (joints, active), side
    assert spec.dof == {"joints": joints, "active": active}
    assert set(spec.urdf_info("left").actuated_joints) == set(spec.urdf_info("right").actuated_joints)


def _lateral_row(spec, side):
    """At the open pose: each non-thumb fingertip's and the thumb base's coordinate along the finger row.

    The row axis is the main direction of the non-thumb fingertips once their spread along the fingers
    (wrist -> tips) is removed; its sign is chosen so that the thumb base lies on the positive side.
    Returns ``(row (n_fingers - 1,), thumb (scalar))`` in metres.
    """
    hs = spec.side(side)
    q = open_pose(spec, side)
    thumb_joint = finger_chain(spec, side, hs.fingertip_links[0])[0]
    thumb_link = spec.urdf_info(side).joint(thumb_joint).child
    pts = link_positions(spec, side, q, [spec.wrist_link, thumb_link, *hs.fingertip_links[1:]])[0]
    wrist, thumb_base, tips = pts[0], pts[1], pts[2:]
    centre = tips.mean(axis=0)
    along = (centre - wrist) / np.linalg.norm(centre - wrist)
    lateral = (tips - centre) - np.outer((tips - centre) @ along, along)
    axis = np.linalg.svd(lateral)[2][0]
    row, thumb = (tips - centre) @ axis, float((thumb_base - centre) @ axis)
    if thumb < 0:
        row, thumb = -row, -thumb
    return row, thumb


@pytest.mark.parametrize("spec,side", hand_side_params())
def test_index_block_finger_is_the_one_next_to_the_thumb(spec, side):
    """Physically: the fingertips listed index -> little run along the palm away from the thumb."""
    assert spec.fingers[0] == "thumb" and spec.fingers[1] == "index"
    row, thumb = _lateral_row(spec, side)
    assert thumb > 0.01, f"thumb base only {thumb * 1000:.1f} mm off the finger row's centre"
    order = list(np.argsort(-row))
    assert order == list(range(len(row))), (
        f"{spec.name}/{side}: along the palm from the thumb's side the fingers are "
        f"{[spec.side(side).fingertip_links[1 + i] for i in order]}, but fingertip_links say "
        f"{list(spec.side(side).fingertip_links[1:])}"
    )
    # and the joints filling the index block are the ones moving that finger
    index_tip = spec.side(side).fingertip_links[1]
    index_joints = {j for j, fj in spec.side(side).faas.items() if 5 <= fj.slot < 10}
    assert index_joints and index_joints <= set(finger_chain(spec, side, index_tip))


@pytest.mark.parametrize("spec,side", hand_side_params(first_party_only=True))
def test_canonical_wrist_frame_is_the_same_on_every_hand(spec, side):
    """Canonical frame (SPEC 3): Z along the fingers, Y toward the thumb on a right hand (away on a left)."""
    hs = spec.side(side)
    q = open_pose(spec, side)
    thumb_joint = finger_chain(spec, side, hs.fingertip_links[0])[0]
    thumb_link = spec.urdf_info(side).joint(thumb_joint).child
    pts = link_positions(spec, side, q, [thumb_link, *hs.fingertip_links[1:]], canonical=True)[0]
    thumb_base, tips = pts[0], pts[1:]
    direction = tips.mean(axis=0) / np.linalg.norm(tips.mean(axis=0))
    assert direction[2] > 0.9, f"fingers point along {np.round(direction, 2)} in the canonical frame, not +Z"
    toward_thumb = 1.0 if side == "right" else -1.0
    assert toward_thumb * (thumb_base[1] - tips[:, 1].mean()) > 0.01
    index_y, last_y = tips[0, 1], tips[-1, 1]
    assert toward_thumb * (index_y - last_y) > 0.02, "the index is not on the thumb's side of the row"
