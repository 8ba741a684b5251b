"""``unidex inspect`` / ``detect`` on the HOI4D and TACO fixtures (MANO sources; CliRunner, isolated registry)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("unidex_sources.hoi4d", reason="the unidex-sources-hoi4d plugin is not importable")
pytest.importorskip("unidex_sources.taco", reason="the unidex-sources-taco plugin is not importable")

from source_support import source_cli  # noqa: E402
from unidex_core.cli import cli  # noqa: E402
from unidex_core.sources.mano import ENV_MANO_DIR, MANO_URL  # noqa: E402
from unidex_sources.hoi4d.synthetic import write_hoi4d  # noqa: E402
from unidex_sources.taco.synthetic import write_taco  # noqa: E402


@pytest.fixture
def run(unidex_registry, monkeypatch):
    import unidex_sources.hoi4d
    import unidex_sources.taco

    monkeypatch.delenv(ENV_MANO_DIR, raising=False)
    return source_cli(unidex_registry, unidex_sources.hoi4d, unidex_sources.taco)


def test_inspect_hoi4d_json_and_export(run, tmp_path):
    fx = write_hoi4d(tmp_path / "hoi4d")
    sid = sorted(fx.sequences)[0]
    (fx.sequences[sid] / "align_depth" / "00002.png").unlink()
    out = tmp_path / "kp.npz"
    res = run("inspect", "--input", fx.root, "--mano-dir", fx.mano_dir, "--json", "--keypoints-out", out)
    assert res.exit_code == 0, res.output
    rep = json.loads(res.output)
    assert rep["source"] == "hoi4d"
    seqs = {s["id"]: s for s in rep["sequences"]}
    assert set(seqs) == set(fx.sequences)
    s = seqs[sid]
    assert s["clips"][0]["language"] == "fill the mug with water from a kettle" and s["fps"] == pytest.approx(15.0)
    assert s["hands"] == {"left": 2, "right": 3} and s["image_size"] == [16, 12]
    assert any("00002.png" in p["message"] for p in s["problems"])
    with np.load(out) as z:
        for side in ("left", "right"):
            np.testing.assert_allclose(z[f"{sid}/{side}_keypoints"], fx.keypoints[sid][side], atol=1e-5)
        np.testing.assert_allclose(z[f"{sid}/T_world_camera"], fx.T_world_camera[sid], atol=1e-9)
    res = run("inspect", "--source", "hoi4d", "--input", fx.root, "--mano-dir", fx.mano_dir,
              "--option", "clips=events")
    assert res.exit_code == 0 and "language: pickup the mug" in res.output


def test_inspect_taco_text_with_awkward_folder_names(run, tmp_path):
    fx = write_taco(tmp_path / "taco")
    res = run("inspect", "--source", "taco", "--input", fx.root, "--mano-dir", fx.mano_dir)
    assert res.exit_code == 0, res.output
    assert "Hand_Poses/(stir, spoon, bowl)/20231105_019" in res.output
    assert "language: stir the bowl with the spoon" in res.output and "30.00 fps" in res.output
    assert "no problems found" in res.output
    assert run("detect", fx.root).output.strip() == "taco"


def test_mano_sources_without_mano_say_where_to_get_it(run, tmp_path):
    fx = write_taco(tmp_path / "taco")
    res = CliRunner().invoke(cli, ["inspect", "--source", "taco", "--input", str(fx.root)])
    assert res.exit_code != 0
    assert MANO_URL in res.output and "--mano-dir" in res.output
