"""FAAS: layout, 6D rotations, encode/decode round trips, masks, chunks and normalisation."""

from __future__ import annotations

import numpy as np
import pytest

from unidex_core import faas
from unidex_core.geometry import invert_transform, make_transform, rotation_from_rpy
from unidex_core.testing.conformance import random_configurations

SIDES = ("right", "left")


def random_rotations(rng, n):
    return rotation_from_rpy(rng.uniform(-np.pi, np.pi, size=(n, 3)))


def random_poses(rng, n):
    return make_transform(random_rotations(rng, n), rng.normal(scale=0.5, size=(n, 3)))


# --- layout --------------------------------------------------------------------------------------
def test_layout_constants_partition_82_dims():
    blocks = [faas.WRIST["right"], faas.WRIST["left"], faas.JOINTS["right"], faas.JOINTS["left"]]
    covered = np.concatenate([np.arange(faas.DIM)[b] for b in blocks])
    assert faas.DIM == 82 and list(covered) == list(range(82))
    assert [b.start for b in blocks] == [0, 9, 18, 50]
    assert faas.FINGER_BASE == {"thumb": 0, "index": 5, "middle": 10, "ring": 15, "little": 20}
    assert faas.EXTRA_SLOTS == (25, 26) and faas.RESERVED_SLOTS == (27, 28, 29, 30, 31)


def test_dim_names_are_unique_and_readable():
    names = faas.dim_names()
    assert len(names) == len(set(names)) == 82
    assert names[0] == "right.wrist.rot0" and names[8] == "right.wrist.z" and names[9] == "left.wrist.rot0"
    assert names[18 + 7] == "right.slot07.index.flex1"
    assert names[50 + 25] == "left.slot25.extra25"
    assert names[-1] == "left.slot31.reserved31"
    assert faas.finger_of_slot(0) == "thumb" and faas.finger_of_slot(24) == "little"
    with pytest.raises(ValueError, match="outside 0..31"):
        faas.finger_of_slot(32)


# --- 6D rotations --------------------------------------------------------------------------------
def test_rot6d_is_the_first_two_columns():
    rng = np.random.default_rng(0)
    R = random_rotations(rng, 50)
    d6 = faas.rot6d_from_matrix(R)
    np.testing.assert_array_equal(d6[:, :3], R[:, :, 0])  # local x axis in the parent frame
    np.testing.assert_array_equal(d6[:, 3:], R[:, :, 1])  # local y axis
    np.testing.assert_allclose(faas.matrix_from_rot6d(d6), R, atol=1e-12)


def test_rot6d_decode_gram_schmidt_on_noisy_input():
    rng = np.random.default_rng(1)
    R = random_rotations(rng, 200)
    d6 = faas.rot6d_from_matrix(R) * rng.uniform(0.5, 2.0, size=(200, 1))  # any scale
    d6[:, 3:] += 0.3 * d6[:, :3]  # y not orthogonal to x
    back = faas.matrix_from_rot6d(d6)
    np.testing.assert_allclose(back @ np.swapaxes(back, -1, -2), np.broadcast_to(np.eye(3), back.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(back), 1.0, atol=1e-12)
    # x keeps its direction, y is x-orthogonalised, z = x cross y: the decode recovers R
    np.testing.assert_allclose(back, R, atol=1e-12)


def test_pose9d_layout_rotation_first_then_translation():
    T = make_transform(rotation_from_rpy([0.1, -0.2, 0.3]), [1.0, 2.0, 3.0])
    p9 = faas.pose9d_from_matrix(T)
    np.testing.assert_array_equal(p9[6:], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(faas.matrix_from_pose9d(p9), T, atol=1e-12)
    np.testing.assert_allclose(faas.matrix_from_pose9d(faas.UNSEEN_POSE9), np.eye(4))


def test_official_order_converter_translation_first_rows():
    rng = np.random.default_rng(2)
    T = random_poses(rng, 64)
    ours = faas.pose9d_from_matrix(T)
    official = faas.pose9d_to_official(ours)
    np.testing.assert_allclose(official[:, 0:3], T[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(official[:, 3:6], T[:, 0, :3], atol=1e-12)  # first ROW
    np.testing.assert_allclose(official[:, 6:9], T[:, 1, :3], atol=1e-12)  # second ROW
    np.testing.assert_allclose(faas.pose9d_from_official(official), ours, atol=1e-12)


def test_official_converter_on_a_known_rotation():
    # 90 degrees about z: columns x'=(0,1,0), y'=(-1,0,0); rows r0=(0,-1,0), r1=(1,0,0)
    T = make_transform(rotation_from_rpy([0.0, 0.0, np.pi / 2]), [0.1, 0.2, 0.3])
    ours = faas.pose9d_from_matrix(T)
    np.testing.assert_allclose(ours, [0, 1, 0, -1, 0, 0, 0.1, 0.2, 0.3], atol=1e-12)
    np.testing.assert_allclose(faas.pose9d_to_official(ours), [0.1, 0.2, 0.3, 0, -1, 0, 1, 0, 0], atol=1e-12)


# --- encode / decode -----------------------------------------------------------------------------
def _sides(spec):
    return [s for s in SIDES if s in spec.sides]


@pytest.mark.parametrize("hand", ["example", "toy5", "toy4"])
def test_round_trip_random_joints_and_wrists(all_specs, hand):
    spec = all_specs[hand]
    rng = np.random.default_rng(3)
    n = 40
    q = {s: random_configurations(spec, s, n, seed=i) for i, s in enumerate(_sides(spec))}
    T = {s: random_poses(rng, n) for s in _sides(spec)}
    vec, mask = faas.encode(spec, q, T)
    assert vec.shape == mask.shape == (n, 82) and mask.dtype == bool
    back = faas.decode(spec, vec)
    assert sorted(back) == sorted(_sides(spec))
    for s in _sides(spec):
        np.testing.assert_allclose(back[s][0], q[s], atol=1e-12)
        np.testing.assert_allclose(back[s][1], T[s], atol=1e-12)
        assert mask[:, faas.WRIST[s]].all()
        fm = faas.faas_map(spec, s)
        assert mask[0, faas.JOINTS[s]].sum() == len(fm.joint_names)
        assert not vec[:, faas.JOINTS[s]][:, ~fm.mask].any()  # undriven slots stay 0


def test_each_side_alone_and_missing_hand_is_identity_zero_unmasked(toy_specs):
    spec = toy_specs["toy5"]
    rng = np.random.default_rng(4)
    for present, absent in (("right", "left"), ("left", "right")):
        q = random_configurations(spec, present, 5)
        T = random_poses(rng, 5)
        vec, mask = faas.encode(spec, {present: q}, {present: T})
        np.testing.assert_array_equal(vec[:, faas.WRIST[absent]], np.tile(faas.UNSEEN_POSE9, (5, 1)))
        assert not vec[:, faas.JOINTS[absent]].any()
        assert not mask[:, faas.WRIST[absent]].any() and not mask[:, faas.JOINTS[absent]].any()
        assert mask[:, faas.WRIST[present]].all()
        np.testing.assert_allclose(faas.decode(spec, vec, sides=[present])[present][0], q, atol=1e-12)
        np.testing.assert_array_equal(mask[0], faas.slot_mask(spec, [present]))


def test_no_hand_at_all_and_unbatched_input(example_spec):
    vec, mask = faas.encode(example_spec, {}, {})
    assert vec.shape == (82,) and not mask.any()
    np.testing.assert_array_equal(vec[:9], faas.UNSEEN_POSE9)
    q = random_configurations(example_spec, "right", 1)[0]
    vec, mask = faas.encode(example_spec, {"right": q}, {"right": np.eye(4)})
    assert vec.shape == (82,)
    np.testing.assert_allclose(faas.decode(example_spec, vec, sides=["right"])["right"][0], q)


def test_scale_and_offset_apply_per_side(toy_specs):
    spec = toy_specs["toy5"]
    names = spec.actuated_joints("left")
    q = np.zeros(len(names))
    q[names.index("index_abd")] = 0.2
    q[names.index("index_mcp")] = 0.5
    vec, _ = faas.encode(spec, {"left": q}, {"left": np.eye(4)})
    left = vec[faas.JOINTS["left"]]
    assert left[6] == pytest.approx(-0.2)  # scale -1 on the left abduction
    assert left[7] == pytest.approx(0.6)  # offset 0.1 on the left mcp
    assert left[0] == pytest.approx(0.0)  # thumb_cmc at 0


def test_encode_errors_name_the_problem(example_spec):
    with pytest.raises(ValueError, match=r"example/right: q has 2 values, expected 6"):
        faas.encode(example_spec, {"right": np.zeros(2)}, {"right": np.eye(4)})
    with pytest.raises(ValueError, match="give both q and T_ref_wrist"):
        faas.encode(example_spec, {"right": np.zeros(6)}, {})
    with pytest.raises(ValueError, match="batch shapes differ"):
        faas.encode(example_spec, {"right": np.zeros((3, 6))}, {"right": np.tile(np.eye(4), (4, 1, 1))})
    with pytest.raises(ValueError, match="82 dims"):
        faas.decode(example_spec, np.zeros(80))


def test_cross_hand_decode_reads_slots_and_enforces_mimic(example_spec, toy_specs):
    src, dst = toy_specs["toy4"], toy_specs["toy5"]  # toy4 has no mimic, toy5 has pip = 0.9 mcp + 0.05
    rng = np.random.default_rng(5)
    q_src = random_configurations(src, "right", 20)
    vec, _ = faas.encode(src, {"right": q_src}, {"right": random_poses(rng, 20)})
    q_dst, _ = faas.decode(dst, vec, sides=["right"])["right"]
    names_src, names_dst = src.actuated_joints("right"), dst.actuated_joints("right")
    for f in ("thumb", "index", "middle", "ring"):
        mcp = q_dst[:, names_dst.index(f"{f}_mcp")]
        np.testing.assert_allclose(mcp, q_src[:, names_src.index(f"{f}_mcp")])  # same slot, same meaning
        np.testing.assert_allclose(q_dst[:, names_dst.index(f"{f}_pip")], 0.9 * mcp + 0.05, atol=1e-12)
    # toy4 has no little finger and no metacarpal: those slots were 0
    assert np.all(q_dst[:, names_dst.index("little_mcp")] == 0.0)
    # without enforcement the slave reads its own slot instead
    q_raw, _ = faas.decode(dst, vec, sides=["right"], enforce_mimic=False)["right"]
    np.testing.assert_allclose(q_raw[:, names_dst.index("index_pip")], q_src[:, names_src.index("index_pip")])
    # and the example hand (index_pip mimics index_mcp x1.05 + 0.02) reads the same vector
    q_ex, _ = faas.decode(example_spec, vec, sides=["right"])["right"]
    ex = example_spec.actuated_joints("right")
    np.testing.assert_allclose(q_ex[:, ex.index("index_pip")], 1.05 * q_ex[:, ex.index("index_mcp")] + 0.02)


# --- action chunks -------------------------------------------------------------------------------
def test_relative_chunk_is_inv_current_times_future_and_inverts():
    rng = np.random.default_rng(6)
    B, H = 3, 30
    cur = np.zeros((B, 82))
    chunk = rng.normal(size=(B, H, 82))
    T_cur = {s: random_poses(rng, B) for s in SIDES}
    T_k = {s: random_poses(rng, B * H).reshape(B, H, 4, 4) for s in SIDES}
    for s in SIDES:
        cur[:, faas.WRIST[s]] = faas.pose9d_from_matrix(T_cur[s])
        chunk[:, :, faas.WRIST[s]] = faas.pose9d_from_matrix(T_k[s])
    rel = faas.relative_chunk(chunk, cur)
    for s in SIDES:
        expect = invert_transform(T_cur[s])[:, None] @ T_k[s]
        np.testing.assert_allclose(faas.matrix_from_pose9d(rel[:, :, faas.WRIST[s]]), expect, atol=1e-10)
    np.testing.assert_array_equal(rel[:, :, 18:], chunk[:, :, 18:])  # joints stay absolute
    np.testing.assert_allclose(faas.absolute_chunk(rel, cur), chunk, atol=1e-10)
    # the step at the current pose is the identity
    same = faas.relative_chunk(cur[:, None, :], cur)
    np.testing.assert_allclose(same[:, 0, :9], np.tile(faas.UNSEEN_POSE9, (B, 1)), atol=1e-12)


# --- normalisation -------------------------------------------------------------------------------
def test_slot_ranges_come_from_the_hands_limits(example_spec, toy_specs):
    lo, hi = faas.slot_ranges([example_spec])
    # example: thumb_rot slot 1 in [-0.2, 1.2] on the right and scale -1 on the left -> [-1.2, 1.2]
    assert (lo[1], hi[1]) == pytest.approx((-1.2, 1.2))
    assert (lo[8], hi[8]) == pytest.approx((0.0, 1.6))  # index_pip limits
    assert lo[0] == hi[0] == 0.0  # no example joint in slot 0
    lo2, hi2 = faas.slot_ranges([example_spec, toy_specs["toy5"]])
    assert (lo2[7], hi2[7]) == pytest.approx((0.0, 1.6))  # toy5 left mcp: [0, 1.5] + 0.1
    assert (lo2[25], hi2[25]) == pytest.approx((-0.1, 0.4))
    assert lo2[27:].tolist() == hi2[27:].tolist() == [0.0] * 5


def test_normalizer_maps_limits_to_unit_range_and_round_trips(example_spec, toy_specs):
    specs = [example_spec, *toy_specs.values()]
    norm = faas.Normalizer.from_hands(specs)
    lo, hi = faas.slot_ranges(specs)
    used = hi > lo
    x_lo = np.concatenate([np.full(18, -1.0), lo, lo])
    x_hi = np.concatenate([np.full(18, 1.0), hi, hi])
    used82 = np.concatenate([np.ones(18, bool), used, used])
    np.testing.assert_allclose(norm.normalize(x_lo)[used82], -1.0)
    np.testing.assert_allclose(norm.normalize(x_hi)[used82], 1.0)
    rng = np.random.default_rng(7)
    x = x_lo + (x_hi - x_lo) * rng.random((100, 82))
    y = norm.normalize(x)
    assert np.all(np.abs(y) <= 1.0 + 1e-12) and np.isfinite(y).all()
    np.testing.assert_allclose(norm.unnormalize(y)[:, used82], x[:, used82], atol=1e-12)
    # zero-range slots: no division by zero, map to 0 and back to the (single) value
    assert not used82.all()
    assert np.all(y[:, ~used82] == 0.0)
    np.testing.assert_array_equal(norm.unnormalize(y)[:, ~used82], 0.0)
    back = faas.Normalizer.from_dict(norm.to_dict())
    np.testing.assert_array_equal(back.normalize(x), y)


def test_normalizer_zero_range_with_nonzero_value():
    low = np.zeros(82)
    high = np.ones(82)
    low[5] = high[5] = 0.3  # a slot every hand holds at 0.3
    norm = faas.Normalizer(low, high)
    y = norm.normalize(np.full(82, 0.3))
    assert y[5] == 0.0 and np.isfinite(y).all()
    assert norm.unnormalize(y)[5] == pytest.approx(0.3)


def test_round_trip_every_installed_hand():
    """Every hand the installed plugins register round-trips (skipped when none is installed)."""
    from unidex_core.registry import build_registry

    reg = build_registry(discover=True)
    names = reg.hands.names()
    if not names:
        pytest.skip("no hand plugin installed")
    rng = np.random.default_rng(8)
    for name in names:
        spec = reg.hands.get(name)
        sides = _sides(spec)
        q = {s: random_configurations(spec, s, 16) for s in sides}
        T = {s: random_poses(rng, 16) for s in sides}
        vec, _ = faas.encode(spec, q, T)
        back = faas.decode(spec, vec)
        for s in sides:
            np.testing.assert_allclose(back[s][0], q[s], atol=1e-9, err_msg=f"{name}/{s}")
            np.testing.assert_allclose(back[s][1], T[s], atol=1e-9, err_msg=f"{name}/{s}")
