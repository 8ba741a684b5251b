"""Run by tests/test_policy_train.py under ``torchrun``: train, then each rank writes its own final weights.

Usage: ``torchrun --nproc_per_node 2 tests/policy_ddp_worker.py DATASET RUN WEIGHTS_DIR``. The in-memory
module of every rank is captured from ``Accelerator.unwrap_model`` (test-only hook; no core change) and written
to ``WEIGHTS_DIR/rank{R}.safetensors`` after ``train`` returns.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path


def main() -> None:
    dataset, run, out = sys.argv[1:4]
    import accelerate
    from safetensors.torch import save_file

    from unidex_core.policy.train import TrainOptions, train

    captured = []
    original = accelerate.Accelerator.unwrap_model

    def unwrap(self, model, *args, **kwargs):
        raw = original(self, model, *args, **kwargs)
        captured.append((self, raw, type(model).__name__))
        return raw

    accelerate.Accelerator.unwrap_model = unwrap
    train(TrainOptions(policy="unidex-vla", datasets=[dataset], out=run, steps=4, batch_size=2, save_every=4,
                       progress=False, overrides={"pc_groups": 8, "pc_group_size": 8, "chunk_size": 8}))
    acc, raw, wrapper = captured[0]
    rank = acc.process_index
    Path(out).mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().contiguous().cpu() for k, v in raw.state_dict().items()}
    save_file(state, str(Path(out) / f"rank{rank}.safetensors"),
              metadata={"world_size": str(acc.num_processes), "wrapper": wrapper,
                        "env_rank": os.environ.get("RANK", "")})


if __name__ == "__main__":
    main()
