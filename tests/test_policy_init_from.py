"""``unidex train --init-from RUN``: post-training starts from a pre-trained run's weights (the paper's recipe), with
its own recipe, data and step count. Checked on DP3 tiny: with a zero learning rate the post-trained weights are the
pre-trained ones bit for bit (AdamW with lr 0 changes nothing), a new ``--recipe`` replaces the old recipe's values
(the documented post-training numbers), and a checkpoint of another policy or architecture is refused clearly.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("diffusers")
pytest.importorskip("lerobot")

from policy_support import installed_registry, use_registry, write_policy_dataset  # noqa: E402

HAND = "inspire"


@pytest.fixture(scope="module")
def reg():
    return installed_registry("dp3", HAND)


@pytest.fixture(scope="module")
def pretrained(reg, tmp_path_factory):
    use_registry(reg)
    root = tmp_path_factory.mktemp("init")
    ds = write_policy_dataset(root / "ds", reg.hands.get(HAND), lengths=(20, 18), points=32)
    _train(["--policy", "dp3", "--dataset", ds, "--steps", 6, "--out", root / "pre", "--val-fraction", 0])
    return ds, root / "pre"


def _train(args, ok=True):
    from click.testing import CliRunner

    from unidex_core.cli import cli

    res = CliRunner().invoke(cli, ["train", "--batch-size", 4, "--no-progress", *map(str, args)])
    if ok:
        assert res.exit_code == 0, res.output + repr(res.exception)
    return res


def _weights(run: Path, step: int):
    from safetensors.torch import load_file

    return load_file(str(run / "checkpoints" / f"step-{step:06d}" / "model.safetensors"))


def test_init_from_starts_at_the_pretrained_weights_with_the_new_recipe(reg, pretrained, tmp_path):
    use_registry(reg)
    ds, pre = pretrained
    post = tmp_path / "post"
    _train(["--policy", "dp3", "--dataset", ds, "--steps", 1, "--out", post, "--init-from", pre,
            "--recipe", "posttrain", "--lr", 0, "--val-fraction", 0])
    a, b = _weights(pre, 6), _weights(post, 1)
    assert set(a) == set(b)
    for k in a:
        assert torch.equal(a[k], b[k]), k
    info = json.loads((post / "run.json").read_text())
    assert info["init_from"]["checkpoint"] == str((pre / "checkpoints" / "step-000006").resolve())
    assert info["init_from"]["step"] == 6
    # the post-training recipe's own values (DP3's posttrain = the paper's: AdamW betas 0.95/0.999, wd 1e-6,
    # 500 warm-up steps), not the pre-trained run's `short` ones; --lr 0 wins over the recipe
    rec = info["recipe"]
    assert info["config"]["recipe"] == "posttrain" and rec["lr"] == 0
    assert rec["betas"] == [0.95, 0.999] and rec["weight_decay"] == 1e-6 and rec["schedule"] == "cosine"
    pre_info = json.loads((pre / "run.json").read_text())
    assert pre_info["config"]["recipe"] == "short" and pre_info["recipe"]["betas"] == [0.9, 0.95]


def test_init_from_refuses_other_policies_and_architectures(reg, pretrained, tmp_path):
    use_registry(reg)
    ds, pre = pretrained
    res = _train(["--policy", "unidex-vla", "--dataset", ds, "--steps", 1, "--out", tmp_path / "a",
                  "--init-from", pre], ok=False)
    assert res.exit_code != 0 and "a 'dp3' checkpoint, not 'unidex-vla'" in res.output, res.output
    res = _train(["--policy", "dp3", "--dataset", ds, "--steps", 1, "--out", tmp_path / "b", "--init-from", pre,
                  "--set", "down_dims=[16, 32]"], ok=False)
    assert res.exit_code != 0 and "do not fit the model" in res.output, res.output
    res = _train(["--policy", "dp3", "--dataset", ds, "--steps", 1, "--out", tmp_path / "c",
                  "--init-from", tmp_path], ok=False)
    assert res.exit_code != 0 and "neither a checkpoint folder" in res.output, res.output
