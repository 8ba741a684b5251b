"""``unidex convert --images``: the video features, read back by lerobot 0.6 in this process.

- the frames lerobot's ``LeRobotDataset`` decodes equal the aligned frames computed here (PSNR > 30 dB),
  and the raw option's frames the source's;
- the layout equals lerobot's own writer's for the same frames (feature entry with its ``info``
  block, ``video_path``, ``videos/<key>/*`` episode columns, (3, 1, 1) stats), and our encoder
  settings are lerobot's defaults;
- the square crop and the intrinsics in ``meta/unidex.json`` (a marker seen through ``K`` lands
  where the resized image has it), landscape and portrait;
- never-present FAAS dims have neutral statistics;
- the stock ``lerobot-train --policy.type=diffusion`` runs 2 steps on the converted dataset.

The kill -9 / ``--resume`` equality with images is in tests/test_convert_executors.py.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyarrow")
pytest.importorskip("torch")
pytest.importorskip("av")

from convert_support import installed_registry, write_synthetic_h2o  # noqa: E402

SIZE = 96
FRAMES = 10
CAM = "observation.images.ego"
RAW = "observation.images.ego_raw"


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(((a.astype(np.float64) - b.astype(np.float64)) ** 2).mean())
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    """One synthetic 96x72 (4:3) H2O sequence converted for Shadow with images, raw images and clouds,
    and the aligned/raw frames recomputed here from the same reader and retargeting."""
    from unidex_core import registry
    from unidex_core.pipeline import ConvertConfig, EpisodeOptions, convert
    from unidex_core.pipeline.alignment import make_frame_fn
    from unidex_core.pipeline.convert import _open_reader
    from unidex_core.pipeline.episode import retarget_clip

    base = tmp_path_factory.mktemp("images")
    inp = write_synthetic_h2o(base / "in", sequences=1, frames=FRAMES, size=(96, 72))
    prev = registry.set_registry(installed_registry())
    try:
        reg = registry.get_registry()
        if "shadow" not in reg.hands.names() or "h2o" not in reg.sources.names():
            pytest.skip("first-party plugins not installed (make install)")
        opts = EpisodeOptions(points=64, image_size=SIZE, raw_images=True)
        s = convert(ConvertConfig(source="h2o", hands=("shadow",), input=str(inp), output=str(base / "ds"),
                                  episode=opts))
        assert s.episodes == 1 and not s.failed
        reader = _open_reader("h2o", {})
        clip = next(iter(reader.clips(next(iter(reader.sequences(str(inp)))))))
        frames = list(clip.frames())
        spec = reg.hands.get("shadow")
        rc = retarget_clip(clip, spec, source="h2o", options=opts, frames=frames)
        fn = make_frame_fn(spec, "h2o", opts)
        per = [fn(frames[int(rc.kept[t])], rc.robot_at(t)) for t in range(rc.num_frames)]
        expected = {k: np.stack([p[k] for p in per]) for k in (CAM, RAW)}
        source = np.stack([frames[int(i)].rgb() for i in rc.kept])
        K_source = np.asarray(frames[0].K)
    finally:
        registry.set_registry(prev)
    return {"root": base / "ds", "expected": expected, "source": source, "K": K_source, "base": base}


def test_native_reader_and_metadata(converted):
    from unidex_core.exchange import load_dataset
    from unidex_core.pointcloud.image import square_crop_box, square_intrinsics

    root = converted["root"]
    ds = load_dataset(root)
    assert ds.validate() == []
    assert ds.video_keys == [CAM, RAW]
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
    assert info["features"][CAM]["shape"] == [SIZE, SIZE, 3] and info["features"][CAM]["dtype"] == "video"
    assert (root / "videos" / CAM / "chunk-000" / "file-000.mp4").is_file()
    # the raw frames are the source frames, centre-cropped and resized
    from unidex_core.pointcloud import to_square

    raw = ds.episode_video(0, RAW)
    want = np.stack([to_square(f, SIZE) for f in converted["source"]])
    assert raw.shape == want.shape and psnr(raw, want) > 30
    # the aligned frames differ from the raw ones where the hands are (human out, robot in)
    aligned = ds.episode_video(0, CAM)
    assert psnr(aligned, converted["expected"][CAM]) > 30
    assert (np.abs(converted["expected"][CAM].astype(int) - converted["expected"][RAW]).max(-1) > 40).mean() > 0.005
    # meta/unidex.json: the crop and the intrinsics of the square frames
    meta = json.loads((root / "meta" / "unidex.json").read_text())["images"]
    assert meta["camera"] == "ego" and meta["features"] == [CAM, RAW] and meta["size"] == [SIZE, SIZE]
    (seq, intr), = meta["intrinsics"].items()
    assert intr["source_size"] == [96, 72] and intr["crop"] == list(square_crop_box(96, 72)) == [12, 0, 72, 72]
    np.testing.assert_allclose(meta["K"], square_intrinsics(converted["K"], 96, 72, SIZE), atol=1e-9)
    # stats: per channel, (3, 1, 1), in [0, 1], close to the decoded frames' own
    stats = json.loads((root / "meta" / "stats.json").read_text())
    for key, frames in ((CAM, aligned), (RAW, raw)):
        st = {k: np.asarray(v) for k, v in stats[key].items()}
        assert all(st[k].shape == (3, 1, 1) for k in ("min", "max", "mean", "std", "q01", "q50", "q99"))
        assert st["count"].tolist() == [FRAMES] and (st["min"] >= 0).all() and (st["max"] <= 1).all()
        np.testing.assert_allclose(st["mean"].reshape(3), frames.reshape(-1, 3).mean(0) / 255, atol=0.02)
        np.testing.assert_allclose(st["std"].reshape(3), frames.reshape(-1, 3).std(0) / 255, atol=0.02)
    # never-present FAAS dims (Shadow right only: the left hand's) get neutral statistics
    from unidex_core import faas

    left = np.r_[faas.WRIST["left"], faas.JOINTS["left"]]
    for key in ("observation.state", "action"):
        st = {k: np.asarray(v) for k, v in stats[key].items()}
        assert (st["mean"][left] == 0).all() and (st["std"][left] == 1).all()
        assert (st["min"][left] == -1).all() and (st["max"][left] == 1).all()


@pytest.mark.parametrize("w,h", [(96, 72), (60, 100)])
def test_square_crop_matches_intrinsics(w, h):
    """A marker at a known 3D point: projected with the square K it lands where the resized image has it."""
    from unidex_core.pointcloud.image import square_intrinsics, to_square

    K = np.array([[80.0, 0, (w - 1) / 2 + 3.0], [0, 80.0, (h - 1) / 2 - 2.0], [0, 0, 1]])
    X = np.array([0.04, -0.03, 0.5])
    u, v = (K @ X)[:2] / X[2]
    yy, xx = np.mgrid[0:h, 0:w]
    blob = 255 * np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * 4.0**2))  # a Gaussian spot centred on (u, v)
    img = np.repeat(np.rint(blob).astype(np.uint8)[..., None], 3, axis=2)
    m = img[..., 0].astype(float)
    ray = np.linalg.solve(K, [(m * xx).sum() / m.sum(), (m * yy).sum() / m.sum(), 1.0])  # the spot's centre
    out = to_square(img, 48).astype(float)[..., 0]
    Ks = square_intrinsics(K, w, h, 48)
    us, vs = (Ks @ ray)[:2] / ray[2]
    ys, xs = np.mgrid[0:48, 0:48]
    cu, cv = (out * xs).sum() / out.sum(), (out * ys).sum() / out.sum()
    assert abs(cu - us) < 0.05 and abs(cv - vs) < 0.05, (cu, us, cv, vs)
    assert Ks[0, 0] == Ks[1, 1]  # square pixels: no stretching


def test_encoder_is_lerobots_default(lerobot_modules):
    from lerobot.configs import rgb_encoder_defaults

    from unidex_core.exchange.video import VideoEncoder, default_encoder

    theirs = rgb_encoder_defaults()
    ours = default_encoder()
    assert ours == VideoEncoder()  # libsvtav1 is in PyAV's wheels
    for f in ("vcodec", "pix_fmt", "g", "crf", "preset", "fast_decode", "extra_options"):
        assert getattr(ours, f) == getattr(theirs, f), f
    assert ours.options() == theirs.get_codec_options(as_strings=True)


@pytest.mark.integration
@pytest.mark.lerobot
def test_lerobot_decodes_frames_and_layout_matches_its_writer(converted, lerobot, tmp_path):
    import pyarrow.parquet as pq
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from unidex_core.exchange import load_dataset

    root = converted["root"]
    ds = LeRobotDataset("unidex/images", root=root)
    assert ds.meta.video_keys == [CAM, RAW]
    got = np.stack([(ds[i][CAM].permute(1, 2, 0).numpy() * 255).round() for i in range(len(ds))])
    assert got.shape == (FRAMES, SIZE, SIZE, 3)
    assert psnr(got, converted["expected"][CAM]) > 30
    raw = np.stack([(ds[i][RAW].permute(1, 2, 0).numpy() * 255).round() for i in range(0, len(ds), 3)])
    assert psnr(raw, load_dataset(root).episode_video(0, RAW)[::3]) > 40  # lerobot's decode = ours

    # the same frames through lerobot's own writer
    ours_info = json.loads((root / "meta" / "info.json").read_text())
    feats = {k: ours_info["features"][k] for k in (CAM, "observation.state")}
    feats = {k: {kk: vv for kk, vv in v.items() if kk != "info"} for k, v in feats.items()}
    state = load_dataset(root).episode(0, ["observation.state"])["observation.state"]
    ref = LeRobotDataset.create("x/ref", fps=ours_info["fps"], features=feats, root=tmp_path / "ref", use_videos=True)
    for t in range(FRAMES):
        ref.add_frame({CAM: converted["expected"][CAM][t], "observation.state": state[t], "task": "t"})
    ref.save_episode()
    ref.finalize()
    ref_info = json.loads((tmp_path / "ref" / "meta" / "info.json").read_text())
    assert ours_info["features"][CAM] == ref_info["features"][CAM]
    assert ours_info["video_path"] == ref_info["video_path"]
    assert (tmp_path / "ref" / "videos" / CAM / "chunk-000" / "file-000.mp4").is_file()
    theirs = pq.read_table(tmp_path / "ref" / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    mine = pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    vcols = [c for c in theirs.column_names if c.startswith(f"videos/{CAM}/") or c.startswith(f"stats/{CAM}/")]
    assert len(vcols) == 14
    for c in vcols:
        assert mine.schema.field(c).type == theirs.schema.field(c).type, c
    for c in ("chunk_index", "file_index", "from_timestamp", "to_timestamp"):
        assert mine.column(f"videos/{CAM}/{c}").to_pylist() == theirs.column(f"videos/{CAM}/{c}").to_pylist(), c
    # order: the video columns come right after the data columns, as lerobot has them
    head = [c for c in theirs.column_names if not c.startswith("stats/")][:11]
    assert [c for c in mine.column_names if c in head] == head
    ref_stats = json.loads((tmp_path / "ref" / "meta" / "stats.json").read_text())[CAM]
    our_stats = json.loads((root / "meta" / "stats.json").read_text())[CAM]
    for k in ("mean", "std", "min", "max"):  # lerobot samples and downsamples frames; we stride by 4
        np.testing.assert_allclose(our_stats[k], ref_stats[k], atol=0.03, err_msg=k)
    assert our_stats["count"] == ref_stats["count"]


@pytest.mark.integration
@pytest.mark.lerobot
def test_stock_diffusion_policy_trains_on_converted_images(converted, lerobot, tmp_path):
    """``lerobot-train --policy.type=diffusion`` (lerobot's own DP) runs 2 steps on the dataset."""
    bin_ = Path(sys.executable).parent / "lerobot-train"
    if not bin_.is_file():
        pytest.skip("lerobot-train is not installed in this environment")
    # observation.faas_mask is bool (lerobot's normaliser casts the stats to the batch's dtype and
    # cannot subtract bools) and observation.pointcloud is 2-D: give DP the state and the camera
    inputs = {"observation.state": {"type": "STATE", "shape": [82]}, CAM: {"type": "VISUAL", "shape": [3, SIZE, SIZE]}}
    cmd = [str(bin_), "--policy.type=diffusion", f"--dataset.root={converted['root']}", "--dataset.repo_id=unidex/x",
           f"--policy.input_features={json.dumps(inputs)}", "--policy.down_dims=[32,64]",
           "--policy.pretrained_backbone_weights=null", "--policy.use_group_norm=true", "--policy.crop_shape=[84,84]",
           "--policy.n_obs_steps=2", "--policy.horizon=8", "--policy.n_action_steps=4", "--policy.drop_n_last_frames=3",
           "--policy.device=cpu", "--policy.push_to_hub=false", "--wandb.enable=false", "--steps=2", "--batch_size=2",
           "--num_workers=0", "--log_freq=1", "--save_checkpoint=false", f"--output_dir={tmp_path / 'out'}"]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", "OMP_NUM_THREADS": "2"}
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-4000:]
    assert "step:2 " in log and "End of training" in log, log[-2000:]
