"""``BaseSourceReader.per_sequence`` keeps a bounded number of parsed sequences (LRU)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from unidex_core.sources import BaseSourceReader, Sequence


class _Counting(BaseSourceReader):
    name = "counting"

    def __init__(self, **options):
        super().__init__(**options)
        self.parsed: list[str] = []

    def can_read(self, root):
        return True

    def find_sequences(self, root):
        return [Sequence(d.name, d, "counting") for d in sorted(root.iterdir())]

    def _parse(self, seq):
        self.parsed.append(seq.id)
        return {"id": seq.id, "data": np.full(1000, len(self.parsed))}

    def load(self, seq):
        return self.per_sequence(seq, self._parse)

    def sequence_clips(self, seq):
        return iter(())


@pytest.fixture
def root(tmp_path):
    for i in range(10):
        (tmp_path / f"s{i}").mkdir()
    return tmp_path


def test_only_the_bound_is_held_after_reading_many_sequences(root):
    r = _Counting()
    assert r.parse_cache_size == BaseSourceReader.parse_cache_size == 4
    seqs = r.sequences(root)
    got = [r.load(s)["id"] for s in seqs]
    assert got == [s.id for s in seqs] and r.parsed == got
    assert len(r._parsed) == 4
    assert [p.name for p in r._parsed] == ["s6", "s7", "s8", "s9"]
    # a kept sequence is not parsed again and becomes the most recent; an evicted one is re-parsed
    assert r.load(seqs[6])["id"] == "s6" and len(r.parsed) == 10
    assert r.load(seqs[0])["id"] == "s0" and r.parsed[-1] == "s0" and len(r.parsed) == 11
    assert [p.name for p in r._parsed] == ["s8", "s9", "s6", "s0"]  # s7 was the least recently used


def test_bound_is_configurable_and_zero_keeps_nothing(root):
    r = _Counting()
    r.parse_cache_size = 1
    seqs = r.sequences(root)
    for s in seqs:
        r.load(s)
        r.load(s)  # a second ask of the same sequence hits the cache
    assert len(r._parsed) == 1 and len(r.parsed) == 10
    r0 = _Counting()
    r0.parse_cache_size = 0
    r0.load(seqs[0])
    r0.load(seqs[0])
    assert len(r0._parsed) == 0 and r0.parsed == ["s0", "s0"]

    class _Big(_Counting):
        parse_cache_size = 100

    big = _Big()
    for s in seqs:
        big.load(s)
    assert len(big._parsed) == 10


def test_failed_parse_is_not_kept(root):
    class _Failing(_Counting):
        def _parse(self, seq):
            self.parsed.append(seq.id)
            raise ValueError("broken")

    r = _Failing()
    seq = r.sequences(root)[0]
    for _ in range(2):
        with pytest.raises(ValueError):
            r.load(seq)
    assert r.parsed == ["s0", "s0"] and len(r._parsed) == 0


def _frames(reader, root):
    out = {}
    for clip in reader.clips(root):
        for f in clip.frames():
            out[(clip.sequence.id, clip.clip_id, f.index)] = (
                f.T_world_camera, {s: (h.valid, h.keypoints) for s, h in f.hands.items()})
    return out


def test_a_real_reader_gives_the_same_results_with_a_small_bound(tmp_path):
    pytest.importorskip("unidex_sources.h2o", reason="the unidex-sources-h2o plugin is not importable")
    from unidex_sources.h2o.reader import H2OReader
    from unidex_sources.h2o.synthetic import SEQUENCE, write_h2o

    fx = write_h2o(tmp_path / "h2o")
    for take in range(1, 6):  # six sequences in all
        shutil.copytree(fx.root / SEQUENCE, fx.root / SEQUENCE.replace("/0", f"/{take}"))
    ref = H2OReader()
    ref.parse_cache_size = 100
    small = H2OReader()
    small.parse_cache_size = 2
    assert len(ref.sequences(fx.root)) == 6
    assert [p.sequence for p in small.problems(fx.root)] == [p.sequence for p in ref.problems(fx.root)]
    a, b = _frames(ref, fx.root), _frames(small, fx.root)
    assert len(ref._parsed) == 6 and len(small._parsed) == 2
    assert a.keys() == b.keys() and len(a) == 6 * 2  # one clip of frames 1-2 per sequence
    for k in a:
        np.testing.assert_array_equal(a[k][0], b[k][0])
        for side in a[k][1]:
            assert a[k][1][side][0] == b[k][1][side][0]
            np.testing.assert_array_equal(a[k][1][side][1], b[k][1][side][1])


# -- the readers that keep per-sequence files and parsed arrays (TACO, HOI4D) -------------------------------
def _copies_taco(tmp_path, n):
    from unidex_sources.taco.reader import TREES
    from unidex_sources.taco.synthetic import SEQUENCES, write_taco

    fx = write_taco(tmp_path / f"taco{n}", torch_tensors=False)
    trip, name = SEQUENCES[1]
    for k in range(n - len(SEQUENCES)):
        for folder in TREES.values():
            src = fx.root / folder / trip / name
            if src.is_dir():
                shutil.copytree(src, fx.root / folder / trip / f"{name}{k:03d}")
    return fx.root, {"mano_dir": str(fx.mano_dir)}


def _copies_hoi4d(tmp_path, n):
    from unidex_sources.hoi4d.synthetic import SEQUENCES, write_hoi4d

    fx = write_hoi4d(tmp_path / f"hoi4d{n}")
    key = SEQUENCES[1].split("/")
    for k in range(n - len(SEQUENCES)):
        new = "/".join(key[:3] + [f"N{10 + k:02d}"] + key[4:])  # another object instance, same camera
        for tree in ("HOI4D_release", "Hand_pose/handpose_left_hand", "Hand_pose/handpose_right_hand"):
            shutil.copytree(fx.root / tree / SEQUENCES[1], fx.root / tree / new)
    return fx.root, {"mano_dir": str(fx.mano_dir)}


def _read_all(reader, root) -> int:
    """Read every frame's hands of every sequence, as a conversion does; the number of frames read."""
    count = 0
    for seq in reader.sequences(root):
        for clip in reader.clips(seq):
            for f in clip.frames():
                count += sum(np.isfinite(h.keypoints).all() for h in f.hands.values()) >= 0
    return count


def _retained_bytes(make_reader, root, unbounded=False):
    """Bytes the reader still holds after reading everything (tracemalloc), and its cache entries."""
    import gc
    import tracemalloc

    reader = make_reader()
    if unbounded:
        reader.parse_cache_size = 10**6
    gc.collect()
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    frames = _read_all(reader, root)
    gc.collect()
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    held = sum(s.size_diff for s in after.compare_to(before, "filename"))
    return held, len(reader._parsed), frames


@pytest.mark.parametrize("source", ["taco", "hoi4d"])
def test_reader_memory_stays_flat_with_the_number_of_sequences(tmp_path, source):
    """Memory held after reading 3 vs 24 sequences: flat with the bound, growing without it (the old readers)."""
    pytest.importorskip(f"unidex_sources.{source}")
    if source == "taco":
        from unidex_sources.taco.reader import TacoReader as R

        copies = _copies_taco
    else:
        from unidex_sources.hoi4d.reader import Hoi4dReader as R

        copies = _copies_hoi4d
    few_root, opts = copies(tmp_path, 3)
    many_root, opts_many = copies(tmp_path, 24)
    for r, o in ((few_root, opts), (many_root, opts_many)):  # warm-up: the module-level bounded caches
        _read_all(R(**o), r)  # (each fixture's MANO model, intrinsics) are not the reader's
    few, few_entries, few_frames = _retained_bytes(lambda: R(**opts), few_root)
    many, many_entries, many_frames = _retained_bytes(lambda: R(**opts_many), many_root)
    grow, grow_entries, _ = _retained_bytes(lambda: R(**opts_many), many_root, unbounded=True)
    assert many_frames > 6 * few_frames // 2  # 8x the sequences were read
    assert few_entries == 3 and many_entries == R.parse_cache_size == 4
    assert grow_entries == 24  # the old behaviour: every sequence kept
    # flat: 8x the sequences hold less than 1.75x the memory (the extra is the 21 more Sequence records),
    # while keeping all of them holds several times more
    print(f"{source}: held {few / 1e3:.0f} kB (3 sequences), {many / 1e3:.0f} kB (24, bounded), "
          f"{grow / 1e3:.0f} kB (24, unbounded)")
    assert many < 1.75 * few, (few, many)
    assert grow > 3 * many, (many, grow)


@pytest.mark.parametrize("source", ["taco", "hoi4d"])
def test_a_sequence_pushed_out_reads_again_the_same(tmp_path, source):
    if source == "taco":
        from unidex_sources.taco.reader import TacoReader as R

        root, opts = _copies_taco(tmp_path, 6)
    else:
        from unidex_sources.hoi4d.reader import Hoi4dReader as R

        root, opts = _copies_hoi4d(tmp_path, 6)
    reader = R(**opts)
    seqs = reader.sequences(root)

    def kps(seq):
        return np.stack([f.hands["right"].keypoints for c in reader.clips(seq) for f in c.frames()])

    first = kps(seqs[0])
    for s in seqs[1:]:
        kps(s)
    assert Path(seqs[0].path) not in reader._parsed  # pushed out
    np.testing.assert_array_equal(kps(seqs[0]), first)
    # a Sequence from another process (a fresh reader that never listed it) reads from its metadata
    np.testing.assert_array_equal(np.stack([f.hands["right"].keypoints for c in R(**opts).clips(seqs[0])
                                            for f in c.frames()]), first)
