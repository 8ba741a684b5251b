"""``unidex convert --report``: a small self-contained HTML report of a converted dataset.

Per hand: a fingertip-residual histogram, one preview point-cloud picture (the middle frame of the
hand's first episode, seen from the camera) and the episode table, each row with the ``unidex view``
line that opens it; PNG images embedded as base64, so the file travels alone. Memory stays bounded on
large datasets: residuals are folded into a fixed histogram episode by episode (only that column is
read), one point cloud is read per hand, and the table lists the first :data:`MAX_ROWS` episodes per hand.
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import numpy as np

__all__ = ["write_report", "view_command", "MAX_ROWS"]

MAX_ROWS = 200
"""Episode rows per hand in the report's table."""


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _middle_cloud(ds, index: int, name: str) -> np.ndarray:
    """``(N, 6)`` the middle frame's point cloud of episode ``index``, reading one row group only."""
    import pyarrow.parquet as pq

    from unidex_core.exchange.reader import column_to_numpy

    pf = pq.ParquetFile(ds.data_file(index))
    rows = np.flatnonzero(pf.read(columns=["episode_index"]).column("episode_index").to_numpy() == index)
    target = int(rows[len(rows) // 2])
    start = 0
    for g in range(pf.num_row_groups):
        n = pf.metadata.row_group(g).num_rows
        if target < start + n:
            col = pf.read_row_group(g, columns=[name]).column(name).slice(target - start, 1)
            return column_to_numpy(col, ds.features[name])[0]
        start += n
    raise IndexError(f"frame {target} not in {ds.data_file(index)}")  # pragma: no cover - consistent files


def view_command(root: str | Path, episode: int) -> str:
    """The shell line that opens ``episode`` of the dataset at ``root`` in the viewer (``unidex view``)."""
    import shlex

    return f"unidex view {shlex.quote(str(Path(root).resolve()))} --episode {int(episode)}"


def write_report(dataset_root: str | Path, out: str | Path) -> Path:
    """Write the HTML report of the dataset at ``dataset_root`` to ``out``."""
    from unidex_core._optional import require

    require("matplotlib", "the conversion report")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from unidex_core.exchange import POINTCLOUD, RESIDUAL, load_dataset
    from unidex_core.pipeline.convert import ResidualStats

    root = Path(dataset_root)
    meta = json.loads((root / "meta" / "unidex.json").read_text())
    ds = load_dataset(root)
    keys = {i: k for k, i in ds.keys.items()}
    lengths = [int(e["length"]) for e in ds.episodes]
    hands: dict[str, dict] = {}
    for i in range(ds.num_episodes):
        key = keys.get(i, str(i))
        h = hands.setdefault(key.rsplit("/", 1)[-1], {"res": ResidualStats(), "rows": [], "episodes": 0,
                                                      "frames": 0, "first": i})
        if RESIDUAL in ds.features:
            h["res"].add(ds.episode(i, [RESIDUAL])[RESIDUAL])
        h["episodes"] += 1
        h["frames"] += lengths[i]
        if len(h["rows"]) < MAX_ROWS:
            h["rows"].append((key, lengths[i], ds.episode_task(i), i))
    parts = [f"<h1>UniDex conversion report</h1><p>{html.escape(str(root))}: source "
             f"<b>{html.escape(str(meta.get('source')))}</b>, hands {html.escape(', '.join(meta.get('hands', [])))}, "
             f"{ds.num_episodes} episodes, {ds.num_frames} frames at {ds.fps} fps, library "
             f"{html.escape(str(meta.get('unidex_version')))}</p>"]
    for hand, h in sorted(hands.items()):
        rs: ResidualStats = h["res"]
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
        if rs.n:
            top = max(1, int(np.ceil(min(rs.max, rs.TOP) / rs.STEP)) + 1)
            width = max(1, top // 40)  # about 40 bars
            counts = np.add.reduceat(rs.hist[:top], np.arange(0, top, width))
            edges = np.arange(len(counts) + 1) * width * rs.STEP
            axes[0].stairs(counts, edges, fill=True, color="#3a7")
            r = rs.result()
            axes[0].set_title(f"{hand}: mean {r['residual_mm_mean']:.1f} mm, p95 {r['residual_mm_p95']:.1f} mm")
        else:
            axes[0].set_title(hand)
        axes[0].set_xlabel("fingertip residual (mm)")
        axes[0].set_ylabel("fingertips x frames")
        if POINTCLOUD in ds.features:
            p = _middle_cloud(ds, h["first"], POINTCLOUD)
            axes[1].scatter(p[:, 0], -p[:, 1], c=np.clip(p[:, 3:6], 0, 1), s=0.5)
            axes[1].set_aspect("equal")
            axes[1].set_title("point cloud (camera view), middle frame")
        else:
            axes[1].axis("off")
            axes[1].text(0.5, 0.5, "no point clouds (source without depth)", ha="center")
        parts.append(f"<h2>{html.escape(hand)}</h2><p>{h['episodes']} episodes, {h['frames']} frames</p>"
                     f"<img src='data:image/png;base64,{_png(fig)}'/>")
        plt.close(fig)
        rows = "".join(f"<tr><td>{html.escape(k)}</td><td>{n}</td><td>{html.escape(t)}</td>"
                       f"<td><code style='user-select:all'>{html.escape(view_command(root, i))}</code></td></tr>"
                       for k, n, t, i in h["rows"])
        more = (f"<p>... and {h['episodes'] - len(h['rows'])} more episodes</p>"
                if h["episodes"] > len(h["rows"]) else "")
        parts.append(f"<table border=1 cellpadding=3><tr><th>episode</th><th>frames</th><th>task</th>"
                     f"<th>view it</th></tr>{rows}</table>{more}")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("<!doctype html><meta charset=utf-8><title>UniDex report</title>" + "".join(parts), encoding="utf-8")
    return out
