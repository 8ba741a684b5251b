"""The restricted unpicklers of MANO models and MANO parameter pickles (HOI4D, TACO) run nothing.

Each malicious pickle below would write a marker file if it were unpickled normally (or by the old
unpickler, which accepted any ``torch.*`` or ``numpy.*`` global). The readers must refuse it with an
error that names the file and the global, and the marker must not exist afterwards.
"""

from __future__ import annotations

import pickle
import sys

import numpy as np
import pytest

from unidex_core.errors import InputError
from unidex_core.sources.mano import RefusedGlobalError, load_mano_model, read_param_pickle


def call_pickle(module: str, name: str, args: tuple) -> bytes:
    """A protocol-2 pickle whose whole content is the call ``module.name(*args)``."""
    body = pickle.dumps(tuple(args), protocol=2)[2:-1]  # the args tuple without PROTO/STOP
    return b"\x80\x02c" + module.encode() + b"\n" + name.encode() + b"\n" + body + b"R."


def writer_code(marker) -> str:
    return f"open({str(marker)!r}, 'w').write('pwned')"


def payloads(marker) -> dict[str, bytes]:
    """Refused global (its label) -> pickle bytes; each would create ``marker``."""
    out = {
        "os.system": call_pickle("os", "system", (f"touch '{marker}'",)),
        "posix.system": call_pickle("posix", "system", (f"touch '{marker}'",)),
        "builtins.eval": call_pickle("builtins", "eval", (writer_code(marker),)),
        "builtins.exec": call_pickle("builtins", "exec", (writer_code(marker),)),
        "__builtin__.eval": call_pickle("__builtin__", "eval", (writer_code(marker),)),  # Python 2 spelling
        "builtins.getattr": call_pickle("builtins", "getattr", (0, "real")),
        "numpy.save": call_pickle("numpy", "save", (str(marker), np.zeros(2))),
    }
    if _torch() is not None:
        out["torch.save"] = call_pickle("torch", "save", ([1, 2], str(marker)))
        out["torch.serialization.save"] = call_pickle("torch.serialization", "save", ([1, 2], str(marker)))
        # torch.load(evil, None, pickle): an explicit pickle_module turns weights_only off
        evil = marker.parent / (marker.name + ".evil.pkl")
        evil.write_bytes(call_pickle("builtins", "exec", (writer_code(marker),)))
        load = b"\x80\x02ctorch\nload\n" + pickle.dumps(str(evil), protocol=2)[2:-1] + \
            b"Nctorch.serialization\npickle\n\x87R."
        out["torch.load"] = load
    return out


def _torch():
    try:
        import torch
    except ImportError:
        return None
    return torch


@pytest.fixture
def marker(tmp_path):
    return tmp_path / "written_by_the_payload.npy"  # .npy: numpy.save keeps the name as is


def test_payloads_really_write_the_marker_when_unpickled_plainly(tmp_path, marker):
    """Guard against a vacuous test: every payload works against a plain ``pickle.loads``."""
    for label, raw in payloads(marker).items():
        if label == "builtins.getattr":
            continue
        if label == "posix.system" and sys.platform == "win32":
            continue
        try:
            pickle.loads(raw)
        except RuntimeError:  # torch.load: the hidden pickle ran, then the magic number check fails
            pass
        assert marker.exists(), label
        marker.unlink()


@pytest.mark.parametrize("allow_torch", [False, True])
def test_param_pickle_refuses_code_and_names_file_and_global(tmp_path, marker, allow_torch):
    for label, raw in payloads(marker).items():
        p = tmp_path / f"{label}.pkl"
        p.write_bytes(raw)
        with pytest.raises(InputError) as exc:
            try:
                read_param_pickle(p, allow_torch=allow_torch)
            finally:
                assert not marker.exists(), f"{label} ran"
        msg = str(exc.value)
        assert str(p) in msg, msg
        assert f"'{label}'" in msg and "refused" in msg, msg
        assert "_reconstruct" in msg and "collections.{OrderedDict,defaultdict}" in msg  # what is allowed
        if allow_torch:
            assert "torch._utils.{_rebuild_tensor_v2," in msg
        assert isinstance(exc.value.__cause__, RefusedGlobalError)
        assert exc.value.__cause__.global_name == label


def test_mano_model_pickle_refuses_code(tmp_path, marker):
    folder = tmp_path / "mano"
    for label, raw in payloads(marker).items():
        folder.mkdir(exist_ok=True)
        (folder / "MANO_RIGHT.pkl").write_bytes(raw)
        with pytest.raises(InputError) as exc:
            try:
                load_mano_model("right", folder)
            finally:
                assert not marker.exists(), f"{label} ran"
        msg = str(exc.value)
        assert "MANO_RIGHT.pkl" in msg and f"'{label}'" in msg and "chumpy" in msg, msg
        (folder / "MANO_RIGHT.pkl").unlink()  # a new mtime for load_mano_model's cache


def test_torch_storage_bytes_are_loaded_weights_only(tmp_path, marker):
    """``torch.storage._load_from_bytes`` is allowed (plain tensor pickles need it), but torch's own
    one calls ``torch.load(weights_only=False)`` on the bytes: a pickle hidden there must not run."""
    torch = pytest.importorskip("torch")
    hidden = call_pickle("builtins", "exec", (writer_code(marker),))
    p = tmp_path / "right_hand.pkl"
    p.write_bytes(call_pickle("torch.storage", "_load_from_bytes", (hidden,)))
    with pytest.raises(InputError) as exc:
        try:
            read_param_pickle(p, allow_torch=True)
        finally:
            assert not marker.exists(), "the pickle hidden in the storage bytes ran"
    msg = str(exc.value)
    assert str(p) in msg and "weights_only" in msg and "refused to load global 'builtins.exec'" in msg, msg
    # a real tensor (and parameter) still loads, on the CPU
    good = tmp_path / "good.pkl"
    good.write_bytes(pickle.dumps({"t": torch.arange(4, dtype=torch.float32)[1:],
                                   "p": torch.nn.Parameter(torch.ones(2, dtype=torch.float64))}))
    d = read_param_pickle(good, allow_torch=True)
    assert d["t"].tolist() == [1.0, 2.0, 3.0] and d["p"].dtype == torch.float64
    with pytest.raises(InputError, match="torch._utils._rebuild_tensor_v2"):
        read_param_pickle(good, allow_torch=False)  # HOI4D-style reading: numpy only


def test_legitimate_numpy_pickles_load(tmp_path):
    d = {"poseCoeff": np.arange(48, dtype=np.float32), "beta": np.float64(0.5), "s": np.zeros(2, "f4,i2"),
         "b": b"\x00\xff", "od": __import__("collections").OrderedDict(a=[1, (2, 3)]), "set": {1}}
    for proto in range(2, pickle.HIGHEST_PROTOCOL + 1):
        p = tmp_path / f"p{proto}.pkl"
        p.write_bytes(pickle.dumps(d, protocol=proto))
        got = read_param_pickle(p)
        np.testing.assert_array_equal(got["poseCoeff"], d["poseCoeff"])
        assert got["beta"] == 0.5 and got["b"] == d["b"] and got["od"] == d["od"] and got["set"] == {1}
        assert got["s"].dtype == d["s"].dtype


def test_numpy1_module_names_are_accepted(tmp_path):
    """Pickles written by numpy 1 name ``numpy.core.multiarray``; numpy 2 ones ``numpy._core``."""
    raw = pickle.dumps(np.arange(3.0), protocol=2)
    for old, new in ((b"numpy._core.multiarray", b"numpy.core.multiarray"),
                     (b"numpy.core.multiarray", b"numpy._core.multiarray")):
        p = tmp_path / "a.pkl"
        p.write_bytes(raw.replace(old, new))
        assert read_param_pickle(p).tolist() == [0.0, 1.0, 2.0]


def test_unidex_inspect_on_taco_with_a_malicious_hand_pose_pickle(unidex_registry, monkeypatch, tmp_path):
    """The public path: ``unidex inspect`` on a TACO folder whose hand-pose pickle calls torch.save."""
    pytest.importorskip("unidex_sources.taco", reason="the unidex-sources-taco plugin is not importable")
    pytest.importorskip("torch")
    from click.testing import CliRunner

    import unidex_sources.taco
    from unidex_core.cli import cli
    from unidex_sources.taco.synthetic import write_taco

    monkeypatch.delenv("UNIDEX_MANO_DIR", raising=False)
    unidex_registry(unidex_sources.taco)
    fx = write_taco(tmp_path / "taco")
    sid = sorted(fx.sequences)[1]  # the torch-tensor sequence
    marker = tmp_path / "pwned.pt"
    pkl = fx.folder(sid, "Hand_Poses") / "right_hand.pkl"
    pkl.write_bytes(call_pickle("torch", "save", ({"owned": 1}, str(marker))))
    res = CliRunner().invoke(cli, ["inspect", "--source", "taco", "--input", str(fx.root),
                                   "--mano-dir", str(fx.mano_dir)], catch_exceptions=False)
    assert not marker.exists(), "the hand-pose pickle ran torch.save"
    assert res.exit_code == 0, res.output
    out = " ".join(res.output.split())
    assert "refused to load global 'torch.save'" in out and "right_hand.pkl" in out, res.output
    assert "no problems found" not in out
    # the other sequence, and the left hand of this one, are still read
    import json

    res = CliRunner().invoke(cli, ["inspect", "--source", "taco", "--input", str(fx.root),
                                   "--mano-dir", str(fx.mano_dir), "--json"], catch_exceptions=False)
    seqs = {s["id"]: s for s in json.loads(res.output)["sequences"]}
    assert seqs[sid]["hands"]["left"] == 3 and seqs[sid]["hands"]["right"] == 0
    assert not marker.exists()


def test_unidex_cap_pickle_refuses_numpy_save(tmp_path):
    """The Vision Pro recording reader shares the restricted unpickler: numpy.save is not an array constructor."""
    import pickle

    from unidex_core.errors import InputError
    from unidex_sources.unidex_cap.vision_pro import _load_pickle

    target = tmp_path / "written_by_payload.npy"

    class Payload:
        def __reduce__(self):
            import numpy

            return (numpy.save, (str(target), [1, 2, 3]))

    bad = tmp_path / "recording.pkl"
    bad.write_bytes(pickle.dumps({"samples": [Payload()]}))
    with pytest.raises(InputError, match=r"recording\.pkl.*numpy.*save"):
        _load_pickle(bad)
    assert not target.exists()
