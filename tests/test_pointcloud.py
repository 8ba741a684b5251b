"""Visual alignment and point clouds: masks, the depth rasteriser, z-merge, back-projection, crop, FPS."""

from __future__ import annotations

import numpy as np
import pytest

from unidex_core.errors import InputError, MissingDependencyError, UnknownNameError
from unidex_core.geometry import invert_transform, make_transform, rotation_from_rpy
from unidex_core.pointcloud import (
    available_fps_backends,
    backproject,
    box_gl_to_cv,
    concat_meshes,
    crop_box,
    farthest_point_indices,
    farthest_point_sample,
    hand_mask_from_keypoints,
    human_hand_mask,
    load_mask_file,
    merge_depth,
    render_depth,
    scene_point_cloud,
    transform,
)
from unidex_core.sources import points_gl_to_cv

W, H = 160, 120
K = np.array([[150.0, 0.0, 79.5], [0.0, 150.0, 59.5], [0.0, 0.0, 1.0]])


def project(p):
    p = np.atleast_2d(p)
    return np.stack([K[0, 0] * p[:, 0] / p[:, 2] + K[0, 2], K[1, 1] * p[:, 1] / p[:, 2] + K[1, 2]], 1)


def open_hand(wrist=(0.0, 0.04, 0.4)):
    """An open right hand in the OpenCV camera frame, fingers pointing up the image (-y)."""
    w = np.asarray(wrist, dtype=float)
    kp = np.zeros((21, 3))
    kp[0] = w
    for f, x in enumerate((-0.03, -0.01, 0.01, 0.03)):  # index .. little MCP + 3 joints
        base = 5 + 4 * f
        for j in range(4):
            kp[base + j] = w + (x, -0.08 - 0.025 * j, 0.0)
    for j in range(4):  # thumb out to the side
        kp[1 + j] = w + (-0.03 - 0.02 * j, -0.02 - 0.015 * j, 0.0)
    return kp


# ----------------------------------------------------------------------------------------------
# masks
# ----------------------------------------------------------------------------------------------
def test_mask_covers_keypoints_and_nothing_far():
    kp = open_hand()
    m = hand_mask_from_keypoints(kp, K, (W, H), radius_m=0.008, dilate_px=2)
    assert m.shape == (H, W) and m.dtype == bool
    uv = np.round(project(kp)).astype(int)
    assert m[uv[:, 1], uv[:, 0]].all()
    # the palm between the wrist and the middle MCP is filled
    mid = np.round(project(0.5 * (kp[0] + kp[9]))).astype(int)[0]
    assert m[mid[1], mid[0]]
    # pixels farther than (radius + dilation) from every bone are free
    yy, xx = np.mgrid[0:H, 0:W]
    dist = np.min(np.hypot(xx[..., None] - project(kp)[:, 0], yy[..., None] - project(kp)[:, 1]), axis=-1)
    assert not m[dist > 25].any()
    assert m.sum() < 0.5 * m.size


def test_mask_dilation_grows_and_absent_hands_paint_nothing():
    kp = open_hand()
    small = hand_mask_from_keypoints(kp, K, (W, H), dilate_px=0)
    big = hand_mask_from_keypoints(kp, K, (W, H), dilate_px=5)
    assert big.sum() > small.sum() and (big | small).sum() == big.sum()
    nan = np.full((21, 3), np.nan)
    both = hand_mask_from_keypoints(np.stack([kp, nan]), K, (W, H), dilate_px=5)
    np.testing.assert_array_equal(both, big)
    behind = kp.copy()
    behind[:, 2] = -0.4
    assert not hand_mask_from_keypoints(behind, K, (W, H)).any()
    with pytest.raises(InputError, match=r"\(21, 3\)"):
        hand_mask_from_keypoints(kp[:20], K, (W, H))


def test_mask_depth_gate_keeps_background_and_foreground():
    kp = open_hand()
    free = hand_mask_from_keypoints(kp, K, (W, H), dilate_px=8)
    depth = np.full((H, W), 1.0, np.float32)  # the table, far behind the hand
    gated = hand_mask_from_keypoints(kp, K, (W, H), dilate_px=8, scene_depth=depth)
    assert not gated.any()  # nothing at the hand's depth: nothing is the hand
    depth[free] = 0.4  # the hand seen where the mask is
    depth[0, 0] = 0  # unknown depth stays masked when the mask covers it
    gated = hand_mask_from_keypoints(kp, K, (W, H), dilate_px=8, scene_depth=depth)
    np.testing.assert_array_equal(gated, free)


def test_load_mask_file_rules(tmp_path):
    from unidex_core.sources.images import write_png

    grey = np.full((4, 5), 255, np.uint8)
    grey[1, 2] = 0
    write_png(tmp_path / "m.png", grey)
    m = load_mask_file(tmp_path / "m.png", "zero_is_hand")
    assert m.shape == (4, 5) and m[1, 2] and m.sum() == 1
    assert load_mask_file(tmp_path / "m.png", "nonzero_is_hand").sum() == 19
    with pytest.raises(UnknownNameError, match="zero_is_hand"):
        load_mask_file(tmp_path / "m.png", "zero_is_hnd")
    assert load_mask_file(tmp_path / "m.png", lambda a: a > 100).sum() == 19


def test_human_hand_mask_priority():
    kp = open_hand()
    pre = np.zeros((H, W), bool)
    pre[0, 0] = True
    calls = []

    def segmenter(rgb, keypoints, K_):
        calls.append((rgb.shape, keypoints.shape, K_.shape))
        return np.ones(rgb.shape[:2], bool)

    rgb = np.zeros((H, W, 3), np.uint8)
    assert human_hand_mask((W, H), K, kp, precomputed=pre, segmenter=segmenter, rgb=rgb).all()
    assert calls == [((H, W, 3), (1, 21, 3), (3, 3))]
    np.testing.assert_array_equal(human_hand_mask((W, H), K, kp, precomputed=pre), pre)
    np.testing.assert_array_equal(human_hand_mask((W, H), K, kp, dilate_px=3),
                                  hand_mask_from_keypoints(kp, K, (W, H), dilate_px=3))
    assert not human_hand_mask((W, H), K).any()
    with pytest.raises(InputError, match="rgb"):
        human_hand_mask((W, H), K, kp, segmenter=segmenter)
    with pytest.raises(InputError, match="shape"):
        human_hand_mask((W, H), K, precomputed=np.zeros((3, 3), bool))


# ----------------------------------------------------------------------------------------------
# rasteriser
# ----------------------------------------------------------------------------------------------
def quad(corners):
    """Two triangles of the quad ``corners (4, 3)`` (in order around it)."""
    return np.asarray(corners, float), np.array([[0, 1, 2], [0, 2, 3]])


def box_mesh(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def pixel_rays():
    v, u = np.mgrid[0:H, 0:W]
    return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones(u.shape)], -1)


def test_render_tilted_plane_matches_analytic_depth():
    # plane n . p = d with a tilt, large enough to cover the whole image
    n = np.array([0.2, -0.3, 1.0])
    d0 = 0.8

    def on_plane(x, y):
        return np.array([x, y, (d0 - n[0] * x - n[1] * y) / n[2]])

    V, F = quad([on_plane(-0.9, -0.9), on_plane(0.9, -0.9), on_plane(0.9, 0.9), on_plane(-0.9, 0.9)])
    depth = render_depth(V, F, K, (W, H))
    assert depth.shape == (H, W) and depth.dtype == np.float32
    expect = d0 / (pixel_rays() @ n)
    assert np.isfinite(depth).all()
    np.testing.assert_allclose(depth, expect, rtol=1e-5)


def test_render_box_occludes_plane_and_silhouette_is_exact():
    plane = quad([[-3, -3, 1.0], [3, -3, 1.0], [3, 3, 1.0], [-3, 3, 1.0]])
    box = box_mesh([-0.05, -0.04, 0.5], [0.05, 0.04, 0.6])
    for order in ((plane, box), (box, plane)):  # painter's order must not matter
        V, F = concat_meshes(order)
        depth = render_depth(V, F, K, (W, H))
        # the box's front face z = 0.5 covers pixels whose rays hit x in [-0.05, 0.05], y in [-0.04, 0.04]
        rays = pixel_rays() * 0.5
        front = (np.abs(rays[..., 0]) <= 0.05) & (np.abs(rays[..., 1]) <= 0.04)
        inner = (np.abs(rays[..., 0]) <= 0.049) & (np.abs(rays[..., 1]) <= 0.039)
        np.testing.assert_allclose(depth[inner], 0.5, rtol=1e-6)
        near = depth < 0.99
        assert (near & ~front).sum() <= 2 * (front.shape[0] + front.shape[1])  # only rim pixels differ
        np.testing.assert_allclose(depth[~near], 1.0, rtol=1e-6)
        assert abs(int(near.sum()) - int(front.sum())) <= 2 * (H + W) // 4


def uv_sphere(radius, centre, n_lat=40, n_lon=80):
    """A closed latitude-longitude sphere ``(V, 3), (F, 3)``, poles on the optical axis."""
    th = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    ph = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    ring = np.stack([np.outer(np.sin(th), np.cos(ph)), np.outer(np.sin(th), np.sin(ph)),
                     np.repeat(np.cos(th)[:, None], n_lon, 1)], -1).reshape(-1, 3)
    v = np.concatenate([[[0, 0, 1]], ring, [[0, 0, -1]]]) * radius + centre
    faces, last = [], len(v) - 1
    for j in range(n_lon):
        k = (j + 1) % n_lon
        faces.append([0, 1 + j, 1 + k])
        faces.append([last, 1 + (n_lat - 2) * n_lon + k, 1 + (n_lat - 2) * n_lon + j])
        for i in range(n_lat - 2):
            a, b = 1 + i * n_lon, 1 + (i + 1) * n_lon
            faces += [[a + j, b + j, b + k], [a + j, b + k, a + k]]
    return v, np.array(faces)


def test_render_sphere_centre_depth_and_empty_background():
    V, F = uv_sphere(0.05, [0.0, 0.0, 0.3])
    depth = render_depth(V, F, K, (W, H))
    c = depth[60, 80]  # pixel ray (0.0033, 0.0033, 1): almost the pole
    assert 0.25 <= c <= 0.252
    hit = np.isfinite(depth)
    assert np.isinf(depth[0, 0]) and np.isinf(depth[~hit]).all()
    # silhouette radius ~ f * r / sqrt(z^2 - r^2) pixels
    r_px = K[0, 0] * 0.05 / np.sqrt(0.3 ** 2 - 0.05 ** 2)
    assert abs(hit.sum() - np.pi * r_px ** 2) < 0.05 * np.pi * r_px ** 2


def test_render_drops_triangles_behind_camera_and_checks_inputs():
    V, F = quad([[-1, -1, -0.5], [1, -1, -0.5], [1, 1, -0.5], [-1, 1, -0.5]])
    assert np.isinf(render_depth(V, F, K, (W, H))).all()
    assert np.isinf(render_depth(np.zeros((0, 3)), np.zeros((0, 3), int), K, (W, H))).all()
    with pytest.raises(InputError, match="faces"):
        render_depth(V, F + 10, K, (W, H))
    # batching over many small groups gives the same image as one batch
    box = box_mesh([-0.05, -0.04, 0.5], [0.05, 0.04, 0.6])
    np.testing.assert_array_equal(render_depth(*box, K, (W, H), max_candidates=7), render_depth(*box, K, (W, H)))


# ----------------------------------------------------------------------------------------------
# merge, back-projection, frames, crop
# ----------------------------------------------------------------------------------------------
def test_merge_removes_human_and_inserts_robot():
    scene_d = np.full((H, W), 0.8, np.float32)
    scene_d[:, :10] = 0  # unknown depth
    rgb = np.full((H, W, 3), 200, np.uint8)
    human = np.zeros((H, W), bool)
    human[20:40, 20:40] = True
    robot = np.full((H, W), np.inf, np.float32)
    robot[30:50, 30:50] = 0.5  # nearer than the scene: replaces it, and fills part of the hole
    robot[80:90, 80:90] = 1.2  # farther than the scene: hidden
    robot[0:5, 0:5] = 1.0  # where the scene is unknown: shown
    d, c = merge_depth(scene_d, rgb, human, robot, robot_color=(10, 20, 30))
    assert d.dtype == np.float32 and c.dtype == np.uint8
    hole = human.copy()
    hole[30:50, 30:50] = False
    assert (d[hole] == 0).all() and (c[hole] == 0).all()
    assert (d[30:50, 30:50] == 0.5).all() and (c[30:50, 30:50] == (10, 20, 30)).all()
    assert (d[80:90, 80:90] == np.float32(0.8)).all() and (c[80:90, 80:90] == 200).all()
    assert (d[0:5, 0:5] == 1.0).all() and (c[0:5, 0:5] == (10, 20, 30)).all()
    assert (d[10:, 5:10] == 0).all()
    d2, _ = merge_depth(scene_d, rgb, None, None)
    np.testing.assert_array_equal(d2, scene_d)
    with pytest.raises(InputError, match="human_mask"):
        merge_depth(scene_d, rgb, human[:5], robot)


def test_backprojection_inverts_projection_and_drops_far_points():
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.3, 1.5, (H, W)).astype(np.float32)
    depth[5, 7] = 0
    depth[6, 7] = np.nan
    depth[7, 7] = 1.15
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    pts = backproject(depth, rgb, K)
    assert pts.dtype == np.float32 and pts.shape[1] == 6
    keep = np.isfinite(depth) & (depth > 0) & (depth <= 1.15)
    assert len(pts) == keep.sum()
    assert (pts[:, 2] <= 1.15).all() and (pts[:, 2] > 0).all()
    uv = project(pts[:, :3].astype(np.float64))
    vv, uu = np.nonzero(keep)
    np.testing.assert_allclose(uv, np.stack([uu, vv], 1), atol=1e-3)
    np.testing.assert_allclose(pts[:, 3:], rgb[keep] / 255.0, atol=1e-6)
    assert (pts[:, 3:] >= 0).all() and (pts[:, 3:] <= 1).all()
    strided = backproject(depth, rgb, K, max_depth=None, stride=2)
    assert len(strided) == (np.isfinite(depth[::2, ::2]) & (depth[::2, ::2] > 0)).sum()
    uv2 = project(strided[:, :3].astype(np.float64))
    np.testing.assert_allclose(uv2, 2 * np.round(uv2 / 2), atol=1e-3)  # even pixels only


def test_transform_and_crop():
    rng = np.random.default_rng(2)
    pts = rng.uniform(-1, 1, (500, 6)).astype(np.float32)
    T = make_transform(rotation_from_rpy([0.3, -0.2, 1.0]), [0.1, 0.2, 0.3])
    back = transform(transform(pts, T), invert_transform(T))
    np.testing.assert_allclose(back, pts, atol=1e-5)
    np.testing.assert_array_equal(transform(pts, T)[:, 3:], pts[:, 3:])
    lo, hi = np.array([-0.5, -0.2, 0.0]), np.array([0.5, 0.3, 0.8])
    c = crop_box(pts, lo, hi)
    inside = ((pts[:, :3] >= lo) & (pts[:, :3] <= hi)).all(1)
    assert len(c) == inside.sum() and ((c[:, :3] >= lo) & (c[:, :3] <= hi)).all()
    with pytest.raises(InputError, match="lo <= hi"):
        crop_box(pts, hi, lo)
    # a box written in the OpenGL camera frame holds the same points once both are in OpenCV
    gl_lo, gl_hi = np.array([-0.4, -0.3, -1.2]), np.array([0.4, 0.2, -0.4])
    p_gl = rng.uniform(-1.5, 1.5, (400, 3))
    in_gl = ((p_gl >= gl_lo) & (p_gl <= gl_hi)).all(1)
    cv_lo, cv_hi = box_gl_to_cv(gl_lo, gl_hi)
    p_cv = points_gl_to_cv(p_gl)
    np.testing.assert_array_equal(((p_cv >= cv_lo) & (p_cv <= cv_hi)).all(1), in_gl)


# ----------------------------------------------------------------------------------------------
# FPS
# ----------------------------------------------------------------------------------------------
def min_pairwise(p):
    d = np.linalg.norm(p[:, None, :3] - p[None, :, :3], axis=-1)
    d[np.diag_indices(len(p))] = np.inf
    return d.min()


def brute_force_fps(xyz, n, start=0):
    picked = [start]
    d = np.linalg.norm(xyz - xyz[start], axis=1)
    for _ in range(n - 1):
        j = int(np.argmax(d))
        picked.append(j)
        d = np.minimum(d, np.linalg.norm(xyz - xyz[j], axis=1))
    return np.array(picked)


@pytest.mark.parametrize("backend", available_fps_backends())
def test_fps_distinct_spread_deterministic(backend):
    rng = np.random.default_rng(3)
    pts = np.concatenate([rng.uniform(-1, 1, (3000, 3)), rng.random((3000, 3))], 1).astype(np.float32)
    idx = farthest_point_indices(pts, 200, backend=backend)
    assert idx.shape == (200,) and len(np.unique(idx)) == 200
    np.testing.assert_array_equal(idx, farthest_point_indices(pts, 200, backend=backend))
    spread = min_pairwise(pts[idx])
    random_spread = max(min_pairwise(pts[rng.choice(len(pts), 200, replace=False)]) for _ in range(5))
    assert spread > 3 * random_spread
    exact = min_pairwise(pts[brute_force_fps(pts[:, :3].astype(np.float64), 200)])
    assert spread >= 0.9 * exact


def test_fps_numpy_is_exact_fps():
    rng = np.random.default_rng(4)
    xyz = rng.normal(size=(700, 3))
    np.testing.assert_array_equal(farthest_point_indices(xyz, 50, backend="numpy"), brute_force_fps(xyz, 50))
    np.testing.assert_array_equal(farthest_point_indices(xyz, 50, start=9, backend="numpy"),
                                  brute_force_fps(xyz, 50, start=9))
    a = farthest_point_indices(xyz, 20, rng=5, backend="numpy")
    np.testing.assert_array_equal(a, farthest_point_indices(xyz, 20, rng=5, backend="numpy"))


def test_fps_pads_by_repetition_and_checks_inputs():
    pts = np.arange(18, dtype=np.float32).reshape(3, 6)
    out, real = farthest_point_sample(pts, 7)
    assert real == 3 and out.shape == (7, 6) and out.dtype == np.float32
    np.testing.assert_array_equal(out, pts[[0, 1, 2, 0, 1, 2, 0]])
    out, real = farthest_point_sample(np.zeros((0, 6), np.float32), 4)
    assert real == 0 and out.shape == (4, 6) and not out.any()
    for missing in set(("fpsample", "open3d")) - set(available_fps_backends()):
        with pytest.raises(MissingDependencyError, match="pip install"):
            farthest_point_indices(np.random.rand(50, 3), 5, backend=missing)
    with pytest.raises(UnknownNameError, match="numpy"):
        farthest_point_indices(np.random.rand(50, 3), 5, backend="quickfps")
    with pytest.raises(InputError, match="NaN"):
        farthest_point_indices(np.full((50, 3), np.nan), 5)
    with pytest.raises(InputError, match="start"):
        farthest_point_indices(np.random.rand(50, 3), 5, start=50, backend="numpy")


# ----------------------------------------------------------------------------------------------
# the whole chain
# ----------------------------------------------------------------------------------------------
def test_scene_point_cloud_replaces_human_hand_by_robot_hand():
    depth = np.full((H, W), 0.8, np.float32)
    rgb = np.full((H, W, 3), 180, np.uint8)
    kp = open_hand(wrist=(0.0, 0.05, 0.45))
    human = hand_mask_from_keypoints(kp, K, (W, H), dilate_px=3)
    depth[hand_mask_from_keypoints(kp, K, (W, H), dilate_px=0)] = 0.45  # the human hand in the depth image
    robot = box_mesh([-0.03, -0.05, 0.55], [0.03, 0.0, 0.6])  # the robot hand (a box) elsewhere in depth
    every, real = scene_point_cloud(depth, rgb, K, human_mask=human, robot_meshes=[robot], n_points=H * W,
                                    return_count=True)  # no downsampling: every pixel's point
    assert not (np.abs(every[:real, 2] - 0.45) < 0.02).any()  # the human hand is gone
    robot_pts = (every[:real, 3:] == 0).all(1)
    face = ((0.55 * np.abs(pixel_rays()[..., 0]) <= 0.03) & (0.55 * pixel_rays()[..., 1] >= -0.05)
            & (pixel_rays()[..., 1] <= 0))
    assert abs(int(robot_pts.sum()) - int(face.sum())) <= 0.25 * face.sum()
    np.testing.assert_allclose(every[:real][robot_pts, 2], 0.55, atol=1e-4)  # the box's front face
    assert np.allclose(every[:real][~robot_pts, 3:], 180 / 255)
    assert real == (~human).sum() + (human & face).sum()  # scene outside the mask + robot inside it
    pts, real = scene_point_cloud(depth, rgb, K, human_mask=human, robot_meshes=[robot], n_points=2000,
                                  return_count=True)
    assert pts.shape == (2000, 6) and pts.dtype == np.float32 and real == 2000
    assert not (np.abs(pts[:, 2] - 0.45) < 0.02).any() and (pts[:, 3:] == 0).all(1).any()
    # crop in another frame, with a camera 1 m above the output frame's origin
    T = make_transform(None, [0.0, 0.0, 1.0])
    cropped = scene_point_cloud(depth, rgb, K, human_mask=human, robot_meshes=[robot], n_points=500,
                                T_out_camera=T, box=([-1, -1, 1.5], [1, 1, 1.7]))
    assert (cropped[:, 2] >= 1.5).all() and (cropped[:, 2] <= 1.7).all()
    assert (cropped[:, 3:] == 0).all()  # only the robot box lies at 0.5-0.7 m
    # everything farther than 1.15 m: an empty, zero-padded cloud
    far, real = scene_point_cloud(np.full((H, W), 2.0, np.float32), rgb, K, n_points=100, return_count=True)
    assert real == 0 and far.shape == (100, 6) and not far.any()


def raycast_depth(V, F, rays):
    """Brute-force reference: nearest ray-triangle hit (Moller-Trumbore) for rays ``(R, 3)`` with z = 1."""
    a, e1, e2 = V[F[:, 0]], V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]
    out = np.full(len(rays), np.inf)
    for s in range(0, len(rays), 256):
        r = rays[s:s + 256, None, :]
        p = np.cross(r, e2[None])
        det = (e1[None] * p).sum(-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            u = (-a[None] * p).sum(-1) * inv
            q = np.cross(-a[None], e1[None])
            v = (r * q).sum(-1) * inv
            t = (e2[None] * q).sum(-1) * inv
        hit = (np.abs(det) > 1e-15) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        out[s:s + 256] = np.where(hit, t, np.inf).min(1)  # t is z for rays with z = 1
    return out


def test_render_posed_hand_mesh_matches_ray_casting(example_spec):
    pytest.importorskip("trimesh")
    from unidex_core.kinematics.meshes import posed_vertices
    from unidex_core.kinematics.numpy_fk import link_poses_numpy
    from unidex_core.pictures import preview_configurations

    side = "right"
    info = example_spec.urdf_info(side)
    _, q_half = preview_configurations(example_spec, side)  # fingers half closed: self-occlusion
    poses = link_poses_numpy(info, dict(zip(info.actuated_joints, q_half[:, None], strict=True)), 1)
    T_camera_base = make_transform(rotation_from_rpy([1.2, 0.3, -0.4]), [0.0, 0.0, 0.35])
    poses = {k: T_camera_base @ v for k, v in poses.items()}  # T_camera_link
    verts, faces = posed_vertices(example_spec, side, poses)
    depth = render_depth(verts[0], faces, K, (W, H))
    hit = np.isfinite(depth)
    assert hit.sum() > 200 and (depth[hit] > 0.2).all() and (depth[hit] < 0.5).all()
    uv = project(verts[0])
    x0, y0 = np.maximum(np.floor(uv.min(0)).astype(int) - 1, 0)
    x1, y1 = np.minimum(np.ceil(uv.max(0)).astype(int) + 1, [W - 1, H - 1])
    assert not hit[:y0].any() and not hit[y1 + 1:].any() and not hit[:, :x0].any() and not hit[:, x1 + 1:].any()
    win = (slice(y0, y1 + 1), slice(x0, x1 + 1))
    ref = raycast_depth(verts[0], faces, pixel_rays()[win].reshape(-1, 3)).reshape(depth[win].shape)
    np.testing.assert_array_equal(np.isfinite(depth[win]), np.isfinite(ref))  # the same silhouette
    both = np.isfinite(ref)
    np.testing.assert_allclose(depth[win][both], ref[both], rtol=1e-5)  # the same nearest surface
