"""``BaseSourceReader.per_sequence`` keeps a bounded number of parsed sequences (LRU)."""

from __future__ import annotations

import shutil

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
    from unidex_sources.h2o.fixtures import SEQUENCE, write_h2o
    from unidex_sources.h2o.reader import H2OReader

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
