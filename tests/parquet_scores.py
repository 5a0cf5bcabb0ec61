"""Best-of-k scores computed from predictions.parquet and agents.parquet alone, with numpy (not amdcli.evaluate),
for the tests that check shipped models against their issue's targets."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq

MISS_M = 2.0


def parquet_scores(pred_path, agents_path, keys) -> dict[tuple[str, int], float]:
    """{(metric, k): mean} for (metric, k) in keys, metric one of minADE / minFDE / MR, over the targets with a valid
    future step; modes in file order (0 = ranked first)."""
    agents = pq.read_table(agents_path, columns=["sample_id", "is_target", "fut_x", "fut_y", "fut_mask"])
    agents = agents.filter(agents["is_target"]).to_pydict()
    truth = {sid: (np.stack([x, y], -1), np.asarray(m, bool))
             for sid, x, y, m in zip(agents["sample_id"], agents["fut_x"], agents["fut_y"], agents["fut_mask"])}
    pred = pq.read_table(pred_path, columns=["sample_id", "mode", "pred_x", "pred_y"]).to_pydict()
    order = np.lexsort((pred["mode"], pred["sample_id"]))
    sid = np.asarray(pred["sample_id"], object)[order]
    xy = np.stack([np.asarray(pred["pred_x"]), np.asarray(pred["pred_y"])], -1)[order]   # [S K, T, 2]
    ids = np.unique(sid)                                                                  # sorted, as sid
    k = len(sid) // len(ids)
    xy = xy.reshape(len(ids), k, *xy.shape[1:])                                           # [S, K, T, 2]
    gt = np.stack([truth[s][0] for s in ids])                                             # [S, T, 2]
    mask = np.stack([truth[s][1] for s in ids])                                           # [S, T]
    keep = mask.any(1)
    xy, gt, mask = xy[keep], gt[keep], mask[keep]
    err = np.linalg.norm(xy - gt[:, None], axis=-1)                                       # [S, K, T]
    ade = (err * mask[:, None]).sum(-1) / mask.sum(-1)[:, None]                           # [S, K]
    last = mask.shape[1] - 1 - np.argmax(mask[:, ::-1], axis=1)                           # [S] last valid step
    fde = err[np.arange(len(err)), :, last]                                               # [S, K]
    miss = np.where(mask[:, None], err, 0.0).max(-1) >= MISS_M                            # [S, K]
    per_mode = {"minADE": ade, "minFDE": fde}
    return {(m, n): float(miss[:, :n].all(1).mean()) if m == "MR" else float(per_mode[m][:, :n].min(1).mean())
            for m, n in keys}
