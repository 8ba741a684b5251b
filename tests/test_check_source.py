"""``check_source``: a source's reader reads back what its own synthetic writer stored.

The reference is the synthetic recording the writer was given (:func:`unidex_core.synthetic.make_recording`);
each faulty reader below has one bug a real reader could have, and the kit must name it.
"""

from __future__ import annotations

import pytest

from unidex_core.testing import check_source
from validate_support import faulty_spec


def test_h2o_passes_with_its_documented_losses():
    from unidex_sources.h2o import SPEC

    rt = check_source(SPEC)["round_trip"]
    # text keypoints, uint16 millimetre depth, lossless PNG colour; H2O's layout fixes 30 fps
    assert rt["frames"] == 6 and rt["sequences"] == 1 and rt["clips"] == 1
    assert rt["max_keypoint_error_m"] < 1e-5 and rt["max_camera_error"] < 1e-9
    assert 0 < rt["max_depth_error_m"] <= 0.0005 + 1e-6
    assert rt["min_mask_agreement"] == 1.0 and rt["max_rgb_mean_abs_error"] == 0.0
    assert (rt["fps"], rt["recorded_fps"]) == (30.0, 15.0)


def test_the_writer_s_folder_is_kept_in_workdir(tmp_path):
    from unidex_sources.h2o import SPEC

    report = check_source(SPEC, frames=3, workdir=tmp_path / "w")
    assert report["workdir"] == str(tmp_path / "w") and report["round_trip"]["frames"] == 3
    assert (tmp_path / "w").is_dir()


@pytest.mark.parametrize("reader, message", [
    ("MillimetreReader", r"keypoints \(camera frame\) differ from the recording's by up to \d+\.?\d* m"),
    ("MirroredWristReader", r"frame 0: right T_world_hand rotation has determinant -1\.000000, not 1 \(a reflection\)"),
    ("ClockResetReader", r"timestamps are not strictly increasing"),
    ("DroppedFrameReader", r"the clips yield frame indices \[0, 1, 2, 3, 4\], expected each of 0\.\.5 once"),
])
def test_a_reader_bug_is_named(reader, message):
    with pytest.raises(AssertionError, match=message) as err:
        check_source(faulty_spec(reader))
    from unidex_sources.h2o import SPEC

    assert str(err.value).startswith(f"source 'broken-h2o' does not conform (reading back what its synthetic writer "
                                     f"{SPEC.synthetic} stored):")


def test_a_reader_named_otherwise_than_its_spec_fails():
    spec = faulty_spec("MillimetreReader").model_copy(update={"name": "other"})
    with pytest.raises(AssertionError, match="is named 'broken-h2o', the spec 'other'"):
        check_source(spec)


def test_a_source_without_a_synthetic_writer_says_what_was_not_run():
    spec = faulty_spec("MillimetreReader").model_copy(update={"synthetic": None})
    report = check_source(spec)
    assert report["round_trip"] is None and "no synthetic writer (SourceSpec.synthetic)" in report["skipped"]
