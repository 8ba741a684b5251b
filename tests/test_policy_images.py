"""Camera images in training windows: ``WindowDataset(with_images=True)`` against lerobot 0.6's own decoder.

The references: the real ``LeRobotDataset`` (its PyAV/torchcodec video decoding of the same file and frame), and the
frames the test wrote (equal within the codec's loss). Also the batch layout ``prepare_batch`` hands to policies and
the deployment API's image conversion.
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("av")

from policy_support import write_policy_dataset  # noqa: E402
from unidex_core.policy.batch import ChunkSpec, TorchNormalizer, prepare_batch  # noqa: E402
from unidex_core.policy.data import DatasetView, WindowDataset, collate  # noqa: E402

FPS, LENGTHS, SIZE = 10, (12, 9), (40, 48)


@pytest.fixture(scope="module")
def reg():
    from unidex_core import registry

    return registry.build_registry(discover=True)


@pytest.fixture(scope="module")
def ds(reg, tmp_path_factory):
    return write_policy_dataset(tmp_path_factory.mktemp("img") / "ds", reg.hands.get("inspire"), lengths=LENGTHS,
                                points=8, fps=FPS, image_size=SIZE)


def test_windows_decode_the_frame_lerobot_decodes(ds):
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError as exc:  # pragma: no cover - lerobot is part of the dev environment
        pytest.skip(f"lerobot not importable: {exc}")
    spec = ChunkSpec(horizon=4)
    theirs = LeRobotDataset(repo_id="local/x", root=ds, video_backend="pyav",
                            delta_timestamps={"action": [d / FPS for d in spec.action_delta_indices()]})
    view = DatasetView(ds)
    assert view.video_keys == ["observation.images.ego"]
    ours = WindowDataset(view, spec, with_points=False, with_images=True)
    # every frame, in an order that seeks backwards and across episodes
    order = list(range(len(ours)))[::-1] + [0, sum(LENGTHS) - 1, LENGTHS[0], 3]
    for i in order:
        a, b = ours[i]["observation.images.ego"], theirs[i]["observation.images.ego"].numpy()
        assert a.shape == b.shape == (3, *SIZE) and a.dtype == b.dtype == np.float32, (i, a.shape, b.shape)
        np.testing.assert_allclose(a, b, atol=1.5 / 255, err_msg=f"frame {i}")


def test_windows_hold_the_written_frames_within_codec_loss(ds, reg):
    from unidex_core.testing.policy_data import episode_arrays, state_image

    ours = WindowDataset(DatasetView(ds), ChunkSpec(horizon=4), with_points=False, with_images=True)
    spec = reg.hands.get("inspire")
    for e, n in enumerate(LENGTHS):
        written = state_image(episode_arrays(spec, n, e, 8)["observation.state"], SIZE)
        start = sum(LENGTHS[:e])
        for t in (0, n // 2, n - 1):
            got = ours[start + t]["observation.images.ego"].transpose(1, 2, 0) * 255
            err = np.abs(got - written[t].astype(np.float32))
            assert err.mean() < 6 and np.percentile(err, 99) < 40, (e, t, err.mean())


def test_prepare_batch_passes_images_per_camera(ds, reg):
    from unidex_core import faas

    norm = TorchNormalizer(faas.Normalizer.from_hands([reg.hands.get(n) for n in reg.hands.names()]))
    w = WindowDataset(DatasetView(ds), ChunkSpec(horizon=4), with_points=False, with_images=True)
    raw = collate([w[0], w[5], w[15]])
    out = prepare_batch(raw, norm, ChunkSpec(horizon=4))
    assert set(out["images"]) == {"ego"} and out["images"]["ego"].shape == (3, 3, *SIZE)
    assert 0.0 <= float(out["images"]["ego"].min()) and float(out["images"]["ego"].max()) <= 1.0
    raw5 = dict(raw, **{"observation.images.ego": raw["observation.images.ego"][:, None]})  # a 1-step window
    torch.testing.assert_close(prepare_batch(raw5, norm, ChunkSpec(horizon=4))["images"]["ego"], out["images"]["ego"])
    assert "images" not in prepare_batch(collate([WindowDataset(DatasetView(ds), ChunkSpec(horizon=4))[0]]), norm,
                                         ChunkSpec(horizon=4))


def test_runner_image_conversion():
    from unidex_core.policy.inference import _chw_float

    hwc = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    chw = _chw_float(hwc)
    assert chw.shape == (3, 2, 3) and chw[1, 1, 2] == np.float32(hwc[1, 2, 1]) / 255
    np.testing.assert_array_equal(_chw_float(chw), chw)
    with pytest.raises(ValueError, match="expected"):
        _chw_float(np.zeros((4, 4)))


def test_missing_video_feature_is_named(ds, tmp_path, reg):
    from unidex_core.errors import InputError

    plain = write_policy_dataset(tmp_path / "plain", reg.hands.get("inspire"), lengths=(5,), points=8, fps=FPS)
    with pytest.raises(InputError, match="no video feature 'observation.images.ego'.*--images"):
        DatasetView(plain).image(0, "observation.images.ego")


def test_mixed_datasets_must_share_sensor_shapes(ds, tmp_path, reg):
    from unidex_core.errors import InputError
    from unidex_core.policy.train import _check_sensors

    spec = reg.hands.get("inspire")
    other = write_policy_dataset(tmp_path / "p16", spec, lengths=(5,), points=16, fps=FPS, image_size=SIZE)
    small = write_policy_dataset(tmp_path / "i32", spec, lengths=(5,), points=8, fps=FPS, image_size=(32, 32))
    plain = write_policy_dataset(tmp_path / "plain", spec, lengths=(5,), points=8, fps=FPS)
    both = {"with_points": True, "with_images": True}
    _check_sensors([DatasetView(ds)], both, "p")  # one dataset: nothing to compare
    with pytest.raises(InputError, match=r"observation.pointcloud differ in shape .*\(8, 6\).*\(16, 6\).*--points"):
        _check_sensors([DatasetView(ds), DatasetView(other)], both, "p")
    with pytest.raises(InputError, match="video features differ in shape"):
        _check_sensors([DatasetView(ds), DatasetView(small)], {"with_points": False, "with_images": True}, "p")
    _check_sensors([DatasetView(ds), DatasetView(small)], {"with_points": True, "with_images": False}, "p")
    with pytest.raises(InputError, match="needs camera images.*--images"):
        _check_sensors([DatasetView(plain)], both, "dp")
