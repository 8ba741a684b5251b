"""``unidex convert --report``: a small self-contained HTML report of a converted dataset.

Residual histogram per hand, episode table, and one preview point-cloud picture per hand
(PNG images embedded as base64, so the file travels alone).
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import numpy as np

__all__ = ["write_report"]


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def write_report(dataset_root: str | Path, out: str | Path) -> Path:
    """Write the HTML report of the dataset at ``dataset_root`` to ``out``."""
    from unidex_core._optional import require

    require("matplotlib", "the conversion report")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from unidex_core.exchange import load_dataset

    root = Path(dataset_root)
    meta = json.loads((root / "meta" / "unidex.json").read_text())
    ds = load_dataset(root)
    keys = {i: k for k, i in ds.keys.items()}
    by_hand: dict[str, list] = {}
    for i in range(ds.num_episodes):
        hand = keys.get(i, "?").rsplit("/", 1)[-1]
        cols = [c for c in ("observation.state", "retarget.residual_mm", "observation.pointcloud") if c in ds.features]
        by_hand.setdefault(hand, []).append({"key": keys.get(i, str(i)), "task": ds.episode_task(i),
                                             "frames": ds.episode(i, cols)})
    parts = [f"<h1>UniDex conversion report</h1><p>{html.escape(str(root))}: source <b>{html.escape(str(meta.get('source')))}</b>, "
             f"hands {html.escape(', '.join(meta.get('hands', [])))}, library {html.escape(str(meta.get('unidex_version')))}</p>"]
    for hand, eps in sorted(by_hand.items()):
        r = np.concatenate([np.asarray(e["frames"]["retarget.residual_mm"], float).ravel() for e in eps])
        r = r[np.isfinite(r)]
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
        axes[0].hist(r, bins=40, color="#3a7")
        axes[0].set_xlabel("fingertip residual (mm)")
        axes[0].set_ylabel("fingertips x frames")
        axes[0].set_title(f"{hand}: mean {r.mean():.1f} mm, p95 {np.percentile(r, 95):.1f} mm" if len(r) else hand)
        pc = eps[0]["frames"].get("observation.pointcloud")
        if pc is not None and len(pc):
            p = np.asarray(pc[len(pc) // 2])
            axes[1].scatter(p[:, 0], -p[:, 1], c=np.clip(p[:, 3:6], 0, 1), s=0.5)
            axes[1].set_aspect("equal")
            axes[1].set_title("point cloud (camera view), middle frame")
        else:
            axes[1].axis("off")
            axes[1].text(0.5, 0.5, "no point clouds (source without depth)", ha="center")
        parts.append(f"<h2>{html.escape(hand)}</h2><img src='data:image/png;base64,{_png(fig)}'/>")
        plt.close(fig)
        rows = "".join(f"<tr><td>{html.escape(e['key'])}</td><td>{len(e['frames']['observation.state'])}</td>"
                       f"<td>{html.escape(e['task'])}</td></tr>" for e in eps)
        parts.append(f"<table border=1 cellpadding=3><tr><th>episode</th><th>frames</th><th>task</th></tr>{rows}</table>")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("<!doctype html><meta charset=utf-8><title>UniDex report</title>" + "".join(parts), encoding="utf-8")
    return out
