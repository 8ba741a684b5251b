"""FAAS semantics: the same slot means the same motion on every hand (SPEC section 2).

Motions are measured in each hand's canonical wrist frame (X into the palm, Z along the fingers, Y
toward the thumb on a right hand), starting from the open pose (all joint slots 0) and increasing one
slot of a FAAS vector that is then decoded with :func:`unidex_core.faas.decode`.
"""

from __future__ import annotations

import numpy as np
import pytest

from hands_support import decode_slots, hand_params, link_positions, open_pose
from unidex_core import faas
from unidex_core.faas import FINGER_BASE

STEP = 0.3  # rad added to one slot


def _open_slots(spec, side) -> np.ndarray:
    """``(32,)`` slot values of the open pose (after clipping to the limits)."""
    return faas.faas_map(spec, side).encode_joints(open_pose(spec, side))


def _tip_motion(spec, side, slot, finger_index, start=None):
    """Canonical-frame displacement ``(3,)`` of one fingertip when ``slot`` grows by ``STEP`` from ``start``."""
    fm = faas.faas_map(spec, side)
    joint = fm.joint_names[list(fm.slots).index(slot)]
    # a mimic slave's own slot only acts when its master is not re-imposed
    independent = joint in spec.urdf_info(side).independent_joints
    s0 = _open_slots(spec, side) if start is None else start
    s1 = s0.copy()
    s1[slot] += STEP
    q = decode_slots(spec, side, np.stack([s0, s1]), enforce_mimic=independent)
    tip = spec.side(side).fingertip_links[finger_index]
    p = link_positions(spec, side, q, [tip], canonical=True)[:, 0]
    return p[1] - p[0]


def _flexion_cases(first_party_only=False):
    cases = []
    for p in hand_params(first_party_only):
        spec = p.values[0]
        for side in spec.sides:
            fm = faas.faas_map(spec, side)
            for k, finger in enumerate(spec.fingers):
                if finger == "thumb":
                    continue
                for slot in range(FINGER_BASE[finger] + 2, FINGER_BASE[finger] + 5):
                    if fm.mask[slot]:
                        cases.append(pytest.param(spec, side, k, slot, id=f"{spec.name}-{side}-slot{slot}"))
    return cases


@pytest.mark.parametrize("spec,side,finger_index,slot", _flexion_cases())
def test_flexion_slot_moves_the_fingertip_toward_the_palm(spec, side, finger_index, slot):
    d = _tip_motion(spec, side, slot, finger_index)
    assert d[0] > 2e-3, f"slot {slot}: tip moved {np.round(d * 1000, 1)} mm (canonical), not toward the palm (+X)"
    assert d[0] > abs(d[1]), "the motion is mostly sideways, not a flexion"


def test_every_first_party_hand_drives_the_proximal_flexion_slots():
    """Each finger of each first-party hand has its proximal flexion (b+2) slot, on both sides."""
    for p in hand_params(first_party_only=True):
        spec = p.values[0]
        for side in spec.sides:
            fm = faas.faas_map(spec, side)
            for finger in spec.fingers[1:]:
                assert fm.mask[FINGER_BASE[finger] + 2], (spec.name, side, finger)


@pytest.mark.parametrize("spec", hand_params())
def test_finger_blocks_leave_the_extra_slot_to_the_thumb(spec):
    """b+0 is the thumb's CMC slot; a finger's ab/adduction belongs in b+1 (the official Allegro used 5/10/15)."""
    for side in spec.sides:
        fm = faas.faas_map(spec, side)
        used = [FINGER_BASE[f] for f in spec.fingers if f != "thumb" and fm.mask[FINGER_BASE[f]]]
        assert not used, f"{side}: slots {used} hold a finger joint"


def _abduction_cases():
    cases = []
    for p in hand_params(first_party_only=True):
        spec = p.values[0]
        for side in spec.sides:
            fm = faas.faas_map(spec, side)
            for k, finger in enumerate(spec.fingers):
                slot = FINGER_BASE[finger] + 1
                if finger != "thumb" and fm.mask[slot]:
                    cases.append(pytest.param(spec, side, k, slot, id=f"{spec.name}-{side}-slot{slot}"))
    return cases


@pytest.mark.parametrize("spec,side,finger_index,slot", _abduction_cases())
def test_abduction_slot_moves_the_fingertip_toward_the_thumb(spec, side, finger_index, slot):
    # from a slightly flexed finger: on the Allegro the ab/adduction axis runs along the straight finger
    start = _open_slots(spec, side)
    start[slot + 1] += 0.6
    d = _tip_motion(spec, side, slot, finger_index, start=start)
    toward_thumb = 1.0 if side == "right" else -1.0
    assert toward_thumb * d[1] > 5e-3, f"slot {slot}: tip moved {np.round(d * 1000, 1)} mm, not toward the thumb"


@pytest.mark.parametrize("spec", hand_params(first_party_only=True))
def test_thumb_rotation_slot_swings_the_thumb_toward_the_palm(spec):
    for side in spec.sides:
        d = _tip_motion(spec, side, 1, 0)
        assert d[0] > 5e-3, f"{side}: thumb tip moved {np.round(d * 1000, 1)} mm for slot 1"


def test_a_vector_from_one_hand_closes_another_hand():
    """Cross-embodiment: Inspire's half-closed fingers, decoded for every other hand, flex its fingers too."""
    from hands_support import registry

    reg = registry()
    src = reg.hands.get("inspire")
    q_src = open_pose(src, "right")
    fm_src = faas.faas_map(src, "right")
    flex = [i for i, n in enumerate(fm_src.joint_names) if "proximal_joint" in n and "thumb" not in n]
    q_src[flex] = 0.8
    q_src = fm_src.decode_joints(fm_src.encode_joints(q_src))  # mimic slaves follow
    slots = fm_src.encode_joints(q_src)
    for p in hand_params(first_party_only=True):
        spec = p.values[0]
        tips = list(spec.side("right").fingertip_links[1:])
        q_open, q_closed = open_pose(spec, "right"), decode_slots(spec, "right", slots)[0]
        x = link_positions(spec, "right", np.stack([q_open, q_closed]), tips, canonical=True)[:, :, 0]
        assert np.all(x[1] - x[0] > 5e-3), f"{spec.name}: fingertips moved {np.round((x[1] - x[0]) * 1000, 1)} mm"
