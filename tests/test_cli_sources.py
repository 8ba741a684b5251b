"""``unidex inspect`` and ``unidex detect`` on the H2O and HOT3D fixtures (CliRunner, isolated registry)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("unidex_sources.h2o", reason="the unidex-sources-h2o plugin is not importable")
pytest.importorskip("unidex_sources.hot3d", reason="the unidex-sources-hot3d plugin is not importable")

from source_support import source_cli  # noqa: E402
from unidex_core.sources.inspect import EXPORT_KEYS  # noqa: E402
from unidex_sources.h2o.synthetic import write_h2o  # noqa: E402
from unidex_sources.hot3d.synthetic import SEQUENCE, write_hot3d  # noqa: E402


@pytest.fixture
def run(unidex_registry):
    import unidex_sources.h2o
    import unidex_sources.hot3d

    return source_cli(unidex_registry, unidex_sources.h2o, unidex_sources.hot3d)


def test_inspect_json_reports_sequences_clips_and_problems(run, tmp_path):
    fx = write_h2o(tmp_path / "h2o")
    (fx.cam4 / "depth" / "000002.png").unlink()
    res = run("inspect", "--source", "h2o", "--input", fx.root, "--json")
    assert res.exit_code == 0, res.output
    rep = json.loads(res.output)
    (seq,) = rep["sequences"]
    assert seq["id"] == "subject1/h1/0" and seq["sequence_frames"] == 3 and seq["num_frames"] == 2
    assert seq["clips"] == [{"clip_id": "000", "start": 1, "end": 3, "num_frames": 2, "language": "pour milk",
                             "fps": 30.0}]
    assert seq["hands"] == {"left": 1, "right": 2}
    assert seq["modalities"] == ["depth", "hands", "rgb"]
    assert seq["image_size"] == [32, 18]
    np.testing.assert_allclose(seq["intrinsics"], fx.K)
    assert [p["message"][:28] for p in seq["problems"]] == ["depth/ lacks frame(s) 000002"]


def test_inspect_text_and_detect_hot3d(run, tmp_path):
    fx = write_hot3d(tmp_path / "hot3d", with_prompt=True)
    res = run("inspect", "--input", fx.root)  # source detected
    assert res.exit_code == 0, res.output
    assert "source hot3d" in res.output and "language: pick up the mug" in res.output
    assert "frames [1, 3)" in res.output and "no pre-extracted RGB/" in res.output
    assert run("detect", fx.root).output.strip() == "hot3d"
    empty = tmp_path / "empty"
    empty.mkdir()
    res = run("detect", empty)
    assert res.exit_code == 1 and "installed sources: h2o, hot3d" in res.output


def test_keypoints_export(run, tmp_path):
    fx = write_hot3d(tmp_path / "hot3d")
    out = tmp_path / "kp.npz"
    res = run("inspect", "--source", "hot3d", "--input", fx.root, "--keypoints-out", out, "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["keypoints_out"]["frames"] == {SEQUENCE: 3}
    with np.load(out) as z:
        assert sorted(z.files) == sorted(f"{SEQUENCE}/{k}" for k in EXPORT_KEYS)
        assert z[f"{SEQUENCE}/timestamps"].shape == (3,)
        for side in ("left", "right"):
            kp = z[f"{SEQUENCE}/{side}_keypoints"]
            assert kp.shape == (3, 21, 3) and z[f"{SEQUENCE}/{side}_T_world_hand"].shape == (3, 4, 4)
            np.testing.assert_allclose(kp, fx.keypoints[side], atol=1e-9)  # NaN where absent, equal_nan
        np.testing.assert_allclose(z[f"{SEQUENCE}/T_world_camera"], fx.T_world_device, atol=1e-12)


def test_unknown_source_and_bad_options(run, tmp_path):
    fx = write_h2o(tmp_path / "h2o")
    res = run("inspect", "--source", "h20", "--input", fx.root)
    assert res.exit_code != 0 and "Unknown source 'h20'" in res.output and "did you mean 'h2o'" in res.output
    res = run("inspect", "--source", "h2o", "--input", fx.root, "--option", "stream=1")
    assert res.exit_code != 0 and "no option(s) ['stream']" in res.output
    res = run("inspect", "--source", "hot3d", "--input", fx.root, "--json")
    assert res.exit_code == 0  # a folder the source cannot read is a reported problem, not a crash
    assert "no hot3d sequence found" in json.loads(res.output)["problems"][0]["message"]
    res = run("inspect", "--source", "hot3d", "--input", tmp_path / "h2o", "--keypoints-out", tmp_path / "k.txt")
    assert res.exit_code != 0 and "must end in .npz" in res.output
