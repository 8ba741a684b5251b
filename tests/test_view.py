"""``unidex view``: single-frame reads, the hand posed from the stored state, the viser app, and the page in Chromium.

The datasets are written here with the real writer from known ground truth (joint angles inside the URDF limits,
canonical wrist and camera poses in the world), so the posed links are checked against that ground truth through
the numpy reference FK, not against the viewer's own decoding of the stored state.
"""

from __future__ import annotations

import shutil
import socket
import time
from pathlib import Path

import numpy as np
import pytest

from optional_support import in_ci, require_optional
from unidex_core import faas
from unidex_core.errors import InputError

FPS = 10
SIZE = 64  # video frames SIZE x SIZE
HAND = "inspire"


@pytest.fixture(scope="module")
def reg():
    from unidex_core import registry as reg_mod

    r = reg_mod.build_registry(discover=True)
    if HAND not in r.hands.names():
        pytest.skip(f"needs the {HAND} hand plugin installed (make test installs it)")
    return r


@pytest.fixture
def registry(reg):
    from unidex_core import registry as reg_mod

    prev = reg_mod.set_registry(reg)
    yield reg
    reg_mod.set_registry(prev)


def _T(R, t):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _truth(spec, n: int, seed: int, sides=("right", "left"), absent=()):
    """Ground truth of one episode: per side q (n, J) and T_world_wrist (n, 4, 4); the camera (n, 4, 4)."""
    rng = np.random.default_rng(seed)
    out = {}
    for k, side in enumerate(sides):
        info = spec.urdf_info(side)
        names = list(spec.actuated_joints(side))
        lim = info.limits()
        lo, hi = np.array([lim[j][0] for j in names]), np.array([lim[j][1] for j in names])
        q = rng.uniform(lo, hi, size=(n, len(names)))
        for j, m in info.mimic.items():  # the URDF's mimic joints follow their masters
            q[:, names.index(j)] = m.multiplier * q[:, names.index(m.master)] + m.offset
        T_world_wrist = np.stack([_T(_rz(0.3 * t + k) @ _rx(0.2 * t), [0.15 * (1 - 2 * k), 0.02 * t, 0.45])
                                  for t in range(n)])
        out[side] = (q, T_world_wrist)
    T_world_cam = np.stack([_T(_rz(0.05 * t) @ _rx(-0.1), [0.01 * t, -0.02, 0.0]) for t in range(n)])
    return out, T_world_cam, np.array([t not in absent for t in range(n)])


def _image(t: int) -> np.ndarray:
    """A frame whose bright vertical bar sits in column block ``t`` (so a decoded frame tells its index)."""
    img = np.full((SIZE, SIZE, 3), 40, np.uint8)
    img[:, 8 * t:8 * t + 8] = 230
    return img


def _write(root: Path, spec, episodes, cloud_points: int | None = 300, camera_pose: bool = True,
           images: bool = True, batch_bytes: int = 8 << 20) -> Path:
    """A finalized dataset: one episode per ``(truth, T_world_cam, present)`` in ``episodes``."""
    from unidex_core.exchange import DatasetWriter, faas_features
    from unidex_core.exchange.features import video_feature
    from unidex_core.geometry import invert_transform

    features = faas_features(pointcloud_points=cloud_points, camera_pose=camera_pose)
    if images:
        features.append(video_feature("observation.images.ego", SIZE, SIZE, FPS))
    w = DatasetWriter(root, fps=FPS, features=features, robot_type=HAND,
                      info_extra={"hands": [HAND], "source": "tests", "sides": ["right", "left"]})
    for e, (truth, T_world_camera, present) in enumerate(episodes):
        n = len(T_world_camera)
        q = {s: v[0] for s, v in truth.items()}
        T_camera_world = {s: invert_transform(T_world_camera) @ v[1] for s, v in truth.items()}
        state, mask = faas.encode(spec, q, T_camera_world)
        state[~present], mask[~present] = faas.encode(spec, {}, {})[0], False
        res = np.full((n, 10), np.nan, np.float32)
        for k, s in enumerate(faas.SIDE_ORDER):
            if s in truth:
                res[:, 5 * k:5 * k + 5] = (np.arange(n)[:, None] + 0.1 * np.arange(5) + 10 * k)
        res[~present] = np.nan
        frames = {"observation.state": state, "action": state, "observation.faas_mask": mask,
                  "retarget.residual_mm": res,
                  "retarget.converged": np.stack([present & ("right" in truth), present & ("left" in truth)], 1)}
        if camera_pose:
            frames["observation.T_world_camera"] = faas.pose9d_from_matrix(T_world_camera)
        if cloud_points:
            rng = np.random.default_rng(e)
            pc = rng.random((n, cloud_points, 6)).astype(np.float32)
            pc[..., :2] = pc[..., :2] * 0.6 - 0.3
            pc[..., 2] = 0.7 + 0.01 * np.arange(n)[:, None]  # a wall in front of the camera, one step a frame
            frames["observation.pointcloud"] = pc
        if images:
            frames["observation.images.ego"] = np.stack([_image(t) for t in range(n)])
        with w.begin_episode(f"seq/clip{e}/{HAND}", batch_bytes=batch_bytes) as rec:
            for t in range(n):  # frame by frame, so that batch_bytes cuts the episode into row groups
                rec.add_frame({k: v[t] for k, v in frames.items()})
            rec.commit(f"Use Inspire hands to task number {e}.")
    w.finalize()
    return root


@pytest.fixture(scope="module")
def dataset(reg, tmp_path_factory):
    """Episode 0: both hands, 6 frames; episode 1: right hand only, no hand at all in frames 1-2."""
    spec = reg.hands.get(HAND)
    ep0 = _truth(spec, 6, 0)
    ep1 = _truth(spec, 4, 1, sides=("right",), absent=(1, 2))
    root = _write(tmp_path_factory.mktemp("view") / "ds", spec, [ep0, ep1], batch_bytes=3 * 300 * 6 * 4)
    return root, [ep0, ep1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _expected_links(spec, side, q_t, T_world_wrist_t):
    """``T_world_link`` from the ground truth: the numpy reference FK at ``q_t``, the base from the wrist."""
    from unidex_core.kinematics.numpy_fk import link_poses_numpy

    info = spec.urdf_info(side)
    poses = link_poses_numpy(info, {n: q_t[k:k + 1] for k, n in enumerate(spec.actuated_joints(side))}, 1)
    T_base_wrist = link_poses_numpy(info, {}, 1)[spec.wrist_link][0].copy()  # the wrist link at the zero pose
    T_base_wrist[:3, :3] = T_base_wrist[:3, :3] @ np.asarray(spec.side(side).R_wrist_canonical, float)
    T_world_base = T_world_wrist_t @ np.linalg.inv(T_base_wrist)
    return {k: T_world_base @ v[0] for k, v in poses.items()}


# -- the frame reader -------------------------------------------------------------------------------
def test_frames_read_single_frames_equal_to_whole_episode_reads(dataset):
    from unidex_core.exchange import load_dataset
    from unidex_core.viewer import DatasetFrames

    root, _ = dataset
    fr = DatasetFrames(root)
    ds = load_dataset(root)
    assert fr.num_episodes == 2 and fr.length(0) == 6 and fr.task(1) == "Use Inspire hands to task number 1."
    assert fr.key(0) == f"seq/clip0/{HAND}" and fr.hand_of(0, [HAND, "shadow"]) == HAND
    assert fr.hand_of(0, ["shadow"]) is None  # not installed: the viewer draws no robot
    for e in range(2):
        whole = ds.episode(e)  # pyarrow read of the whole episode with a filter: the independent path
        video = ds.episode_video(e, "observation.images.ego")  # every frame decoded in order (not seeking)
        for t in range(fr.length(e)):
            f = fr.frame(e, t)
            np.testing.assert_array_equal(f.state, whole["observation.state"][t])
            np.testing.assert_array_equal(f.mask, whole["observation.faas_mask"][t])
            np.testing.assert_array_equal(f.cloud, whole["observation.pointcloud"][t])
            np.testing.assert_array_equal(f.residual_mm, whole["retarget.residual_mm"][t])
            np.testing.assert_allclose(f.T_world_camera[:3, :3].T @ f.T_world_camera[:3, :3], np.eye(3), atol=1e-6)
            np.testing.assert_allclose(faas.pose9d_from_matrix(f.T_world_camera),
                                       whole["observation.T_world_camera"][t], atol=1e-6)
            assert f.timestamp == pytest.approx(t / FPS)
            img = f.images["observation.images.ego"]
            np.testing.assert_array_equal(img, video[t])
            bars = img[SIZE // 2].reshape(-1, 8, 3).mean(axis=(1, 2))
            assert int(np.argmax(bars)) == t  # the frame that was written at t
            # one row group (3 frames here) is held, never the episode
            assert fr._rg[3].num_rows <= 3 < fr.length(0)
    with pytest.raises(InputError, match=r"episode 2 does not exist; valid episodes: 0\.\.1"):
        fr.frame(2, 0)
    with pytest.raises(InputError, match=r"episode 1 has frames 0\.\.3, not 4"):
        fr.frame(1, 4)
    fr.close()


def test_frames_stream_a_large_row_group_in_batches(reg, tmp_path):
    from unidex_core.exchange import load_dataset
    from unidex_core.viewer import DatasetFrames

    spec = reg.hands.get(HAND)
    root = _write(tmp_path / "big", spec, [_truth(spec, 12, 3, sides=("right",))], cloud_points=50, images=False)
    fr = DatasetFrames(root)
    assert fr._parquet(fr.ds.data_file(0)).num_row_groups == 1  # the whole episode in one row group
    fr.max_row_group_bytes, fr.stream_rows = 1, 4  # treat it as large: streamed 4 rows at a time
    whole = load_dataset(root).episode(0)
    for t in (0, 1, 5, 11, 2, 9):  # forward continues the stream, backward restarts it
        f = fr.frame(0, t)
        np.testing.assert_array_equal(f.state, whole["observation.state"][t])
        np.testing.assert_array_equal(f.cloud, whole["observation.pointcloud"][t])
        assert f.timestamp == pytest.approx(t / FPS)
        assert fr._rg[3].num_rows == 4 and fr._rg[2] == 4 * (t // 4)


def test_pose_frame_links_match_the_reference_fk_at_the_ground_truth(reg, dataset):
    from unidex_core.viewer import DatasetFrames, pose_frame

    root, eps = dataset
    spec = reg.hands.get(HAND)
    fr = DatasetFrames(root)
    for e, (truth, T_world_camera, present) in enumerate(eps):
        for t in range(len(T_world_camera)):
            f = fr.frame(e, t, images=False)
            posed = pose_frame(spec, f.state, f.mask, f.T_world_camera)
            assert set(posed) == ({s for s in truth} if present[t] else set())
            for side, p in posed.items():
                q, T_world_wrist = truth[side]
                np.testing.assert_allclose(p.q, q[t], atol=1e-5)  # stored float32
                want = _expected_links(spec, side, q[t], T_world_wrist[t])
                assert set(p.T_world_link) == set(want)
                for link, T in want.items():
                    np.testing.assert_allclose(p.T_world_link[link], T, atol=2e-5, err_msg=f"{side} {link}")
                R_c = np.asarray(spec.side(side).R_wrist_canonical, float)
                W = p.T_world_link[spec.wrist_link]
                np.testing.assert_allclose(W[:3, :3] @ R_c, T_world_wrist[t][:3, :3], atol=2e-5)  # the stored wrist
                np.testing.assert_allclose(W[:3, 3], T_world_wrist[t][:3, 3], atol=2e-5)


# -- the viser app (no browser) -------------------------------------------------------------------
def test_viewer_sends_the_posed_links_hides_absent_hands_and_switches_episodes(registry, dataset):
    require_optional("viser", "the viewer needs viser")
    from unidex_core.viewer.app import DatasetViewer

    root, eps = dataset
    spec = registry.hands.get(HAND)
    app = DatasetViewer(root, port=_free_port())
    try:
        truth, _, _ = eps[0]
        s = app.show(0, 3)
        assert (s.episode, s.frame, s.hand) == (0, 3, HAND)
        for side in ("right", "left"):
            want = _expected_links(spec, side, truth[side][0][3], truth[side][1][3])
            sent = {link: T for (sd, link), T in s.sent.items() if sd == side}
            assert sent, side
            for link, T in sent.items():  # read back from the viser handles (quaternion + position)
                np.testing.assert_allclose(T, want[link], atol=5e-5, err_msg=f"{side} {link}")
        assert "frame 3 / 5" in app.status.content and "right.thumb 3.0" in app.status.content
        assert "left.little 13.4" in app.status.content
        # the episode picker: episode 1 (right only; frames 1-2 without any hand)
        app.picker.value = app._labels_ep[1]
        assert app.state.episode == 1 and app.state.frame == 0 and int(app.scrubber.max) == 3
        assert "task number 1" in app.episode_md.content
        assert {sd for sd, _ in app.state.sent} == {"right"}
        assert all(not h.visible for (hd, sd, _), h in app._links.items() if sd == "left")
        app.scrubber.value = 1
        assert app.state.frame == 1 and app.state.sent == {} and not app.state.posed
        assert all(not h.visible for h in app._links.values())
        assert all(not h.visible for h in app._labels.values())
        app.scrubber.value = 3
        assert {sd for sd, _ in app.state.sent} == {"right"}
        app.play.value = True  # play walks the frames at the dataset's fps and wraps around
        seen = set()
        deadline = time.time() + 20
        while time.time() < deadline and len(seen) < 4:
            seen.add(app.state.frame)
            time.sleep(0.02)
        app.play.value = False
        assert seen == {0, 1, 2, 3}
    finally:
        app.stop()


def test_dataset_without_clouds_images_or_camera_pose(registry, tmp_path):
    require_optional("viser", "the viewer needs viser")
    from unidex_core.viewer.app import DatasetViewer

    spec = registry.hands.get(HAND)
    ep = _truth(spec, 3, 2, sides=("left",))
    root = _write(tmp_path / "plain", spec, [ep], cloud_points=None, camera_pose=False, images=False)
    app = DatasetViewer(root, port=_free_port())
    try:
        s = app.show(0, 2)
        assert s.data.cloud is None and s.data.images == {} and not app.images
        np.testing.assert_array_equal(s.data.T_world_camera, np.eye(4))  # the world is the camera frame
        # without a camera pose the stored wrist is the world wrist up to the stored camera (here the ground truth's)
        T_camera_world = np.linalg.inv(ep[1][2]) @ ep[0]["left"][1][2]
        W = s.posed["left"].T_world_link[spec.wrist_link]
        np.testing.assert_allclose(W[:3, 3], T_camera_world[:3, 3], atol=2e-5)
        assert "no point cloud in this dataset" in app.status.content
    finally:
        app.stop()


def test_cli_errors_and_report_link(registry, dataset, tmp_path):
    from click.testing import CliRunner

    from unidex_core.cli import cli
    from unidex_core.pipeline.report import write_report

    root, _ = dataset
    r = CliRunner().invoke(cli, ["view", str(root), "--episode", "7"])
    assert r.exit_code == 1 and "episode 7 does not exist; valid episodes: 0..1" in r.output
    (tmp_path / "empty").mkdir()
    r = CliRunner().invoke(cli, ["view", str(tmp_path / "empty")])
    assert r.exit_code == 1 and "not a LeRobot dataset" in r.output
    html = write_report(root, tmp_path / "report.html").read_text()
    assert f"unidex view {Path(root).resolve()} --episode 1</code>" in html


def test_cli_serves_until_interrupted_and_prints_the_url(reg, dataset):
    """The real command in its own process: it prints the URL, the page is served there, Ctrl+C (SIGINT) stops it."""
    import os
    import signal
    import subprocess
    import sys
    import urllib.request

    require_optional("viser", "the viewer needs viser")
    root, _ = dataset
    port = _free_port()
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-c", "from unidex_core.cli import main; main()", "view", str(root),
                             "--episode", "1", "--port", str(port)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    try:
        url, lines, deadline = None, [], time.time() + 90
        while url is None and time.time() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if line.startswith("dataset viewer on "):
                url = line.split()[3]
        assert url == f"http://127.0.0.1:{port}", "".join(lines)
        with urllib.request.urlopen(url + "/", timeout=30) as r:
            assert r.status == 200 and b"<html" in r.read().lower()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
        assert proc.returncode == 0 and "viewer stopped" in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


# -- the page in a real browser -------------------------------------------------------------------
def _chromium() -> str:
    chromium = shutil.which("chromium")
    if chromium is None:
        msg = "the browser test needs Debian's chromium (apt-get install chromium)"
        if in_ci():
            pytest.fail(f"{msg}; CI is set, so this is a failure, not a skip", pytrace=False)
        pytest.skip(msg)
    return chromium


@pytest.mark.integration
def test_page_loads_and_the_scrubber_changes_the_frame(registry, dataset, tmp_path):
    require_optional("viser", "the viewer needs viser")
    sync_api = require_optional("playwright.sync_api", "the browser test needs playwright")
    chromium = _chromium()
    from unidex_core.viewer.app import DatasetViewer

    root, _ = dataset
    app = DatasetViewer(root, port=_free_port())
    shot = tmp_path / "view.png"
    try:
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=[
                "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"])
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(app.url + "/")
            page.get_by_text("UniDex dataset viewer").first.wait_for(timeout=60000)
            page.get_by_text("frame 0 / 5").first.wait_for(timeout=30000)
            slots0 = app.slots_md.content
            slider = page.get_by_role("slider").first
            slider.focus()
            for _ in range(2):
                page.keyboard.press("ArrowRight")
            deadline = time.time() + 30
            while time.time() < deadline and app.state.frame != 2:
                time.sleep(0.1)
            assert app.state.frame == 2, "moving the scrubber did not change the server's frame"
            page.get_by_text("frame 2 / 5").first.wait_for(timeout=30000)  # what the page shows
            assert app.slots_md.content != slots0
            first_slot = app.slots_md.content.splitlines()[2].split("|")[2].strip()  # row 1, right value
            page.get_by_text(first_slot).first.wait_for(timeout=10000)
            page.add_style_tag(content=".mantine-Notification-root { display: none; }")  # the "software WebGL" notice
            time.sleep(1.5)  # let WebGL draw the scene before the picture
            page.screenshot(path=str(shot))
            browser.close()
    finally:
        app.stop()
    art = Path(__file__).parent / "artifacts"
    art.mkdir(exist_ok=True)
    shutil.copyfile(shot, art / "view.png")
