"""cases.html: a model's worst cases and a sample of its tail in one self-contained page, faster to look through
than one PNG per case. A list sorted by error (filter by tier, click or press j / k to move) beside the case
drawn in the target frame: lanes, neighbours, history, ground truth and every mode (the first ranked in bold).
No server and no network: the cases are JSON inside the file, drawn as SVG by the script inside it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from amdcli.atomic import atomic_path
from amdcli.data.samples import SampleSet

DECIMALS = 2            # centimetres: what the eye can tell apart on a panel some tens of metres wide


def _xy(points: np.ndarray, mask: np.ndarray) -> list:
    return np.round(points[mask], DECIMALS).tolist()


def case_record(samples: SampleSet, row: int, local: np.ndarray, prob: np.ndarray, info: dict) -> dict:
    """One case as the page draws it: row indexes `samples`; local [K, T_f, 2] and prob [K] in ranking order;
    `info` the list's columns (sample id, agent, errors, tier)."""
    a = samples.arrays
    lanes = [_xy(lane, m) for lane, m in zip(a["lane_nodes"][row], a["lane_node_mask"][row]) if m.any()]
    nbrs = [_xy(nb, m) for nb, m, ok in zip(a["nbr_hist"][row], a["nbr_hist_mask"][row], a["nbr_mask"][row])
            if ok and m.any()]
    return {**info, "lanes": lanes, "nbrs": nbrs,
            "hist": _xy(a["target_hist"][row], a["target_hist_mask"][row]),
            "fut": _xy(a["target_fut"][row], a["target_fut_mask"][row]),
            "modes": np.round(local, DECIMALS).tolist(), "prob": np.round(prob, 4).tolist()}


PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
body{font:13px system-ui,sans-serif;margin:0;display:flex;height:100vh}
#side{width:430px;overflow-y:auto;border-right:1px solid #ccc}
#side table{border-collapse:collapse;width:100%}
#side td,#side th{padding:2px 6px;text-align:right;white-space:nowrap}
#side td:first-child,#side th:first-child{text-align:left}
#side tr.case{cursor:pointer} #side tr.on{background:#ffe9a8}
#main{flex:1;display:flex;flex-direction:column;padding:8px}
#plot{flex:1;min-height:0} svg{width:100%;height:100%}
.lane{stroke:#ccc;fill:none}.nbr{stroke:#9467bd;fill:none;opacity:.5}.hist{stroke:#1f77b4;fill:none}
.fut{stroke:#2ca02c;fill:none;stroke-dasharray:6 4}.mode{stroke:#d62728;fill:none}
</style></head><body>
<div id="side"><div style="padding:6px"><b>__TITLE__</b><br>
model <select id="model"></select> tier <select id="tier"><option value="">all</option></select>
<br><small>j / k or the arrow keys: next / previous case</small></div>
<table><thead><tr><th>sample</th><th>minADE</th><th>minFDE</th><th>tier</th></tr></thead>
<tbody id="rows"></tbody></table></div>
<div id="main"><div id="caption"></div><div id="plot"></div>
<div><small>blue: history, green dashed: ground truth, red: modes (bold: ranked first, opacity by probability),
purple: neighbours, grey: lanes; metres in the target's frame (x along its heading)</small></div></div>
<script id="cases" type="application/json">__CASES__</script>
<script>
"use strict";
const DATA = JSON.parse(document.getElementById("cases").textContent);
function path(points, cls, width, opacity) {
  if (!points.length) return "";
  const d = points.map((p, i) => (i ? "L" : "M") + p[0] + " " + (-p[1])).join("");
  return `<path class="${cls}" d="${d}" stroke-width="${width}" opacity="${opacity}"` +
         ` vector-effect="non-scaling-stroke"/>`;
}
function svgFor(c) {
  const pts = c.hist.concat(c.fut, ...c.modes);
  const xs = pts.map(p => p[0]), ys = pts.map(p => -p[1]);
  const lo = [Math.min(...xs), Math.min(...ys)], hi = [Math.max(...xs), Math.max(...ys)];
  const half = Math.max(Math.max(hi[0] - lo[0], hi[1] - lo[1]) / 2 + 1.5, 3);
  const cx = (lo[0] + hi[0]) / 2, cy = (lo[1] + hi[1]) / 2;
  const top = Math.max(...c.prob);
  let body = c.lanes.map(l => path(l, "lane", 1, 1)).join("") + c.nbrs.map(n => path(n, "nbr", 1, 1)).join("");
  for (let j = c.modes.length - 1; j >= 0; j--)
    body += path(c.modes[j], "mode", j ? 1 : 3, j ? 0.25 + 0.6 * c.prob[j] / top : 1);
  body += path(c.hist, "hist", 2, 1) + path(c.fut, "fut", 2, 1);
  return `<svg xmlns="http://www.w3.org/2000/svg" viewBox="${cx - half} ${cy - half} ${2 * half} ${2 * half}">` +
         `${body}</svg>`;
}
let shown = [], at = 0;
function show(i) {
  if (!shown.length) return;
  at = (i + shown.length) % shown.length;
  const c = shown[at];
  document.getElementById("plot").innerHTML = svgFor(c);
  document.getElementById("caption").textContent = `${c.sample_id} (agent ${c.agent}): minADE ${c.min_ade} m, ` +
    `minFDE ${c.min_fde} m, first mode p = ${c.prob[0]}, ${c.kind}${c.tier ? ", " + c.tier : ""}`;
  document.querySelectorAll("tr.case").forEach((r, k) => r.classList.toggle("on", k === at));
}
function fill() {
  const model = document.getElementById("model").value, tier = document.getElementById("tier").value;
  shown = DATA.models[model].filter(c => !tier || c.tier === tier);
  document.getElementById("rows").innerHTML = shown.map((c, k) =>
    `<tr class="case" data-k="${k}"><td>${c.sample_id}</td><td>${c.min_ade}</td><td>${c.min_fde}</td>` +
    `<td>${c.tier || ""}</td></tr>`).join("");
  document.querySelectorAll("tr.case").forEach(r => r.onclick = () => show(+r.dataset.k));
  show(0);
}
if (typeof document !== "undefined" && document.getElementById("model")) {
  const models = Object.keys(DATA.models), tiers = new Set();
  models.forEach(m => DATA.models[m].forEach(c => c.tier && tiers.add(c.tier)));
  document.getElementById("model").innerHTML = models.map(m => `<option>${m}</option>`).join("");
  document.getElementById("tier").innerHTML += [...tiers].sort().map(t => `<option>${t}</option>`).join("");
  document.getElementById("model").onchange = fill;
  document.getElementById("tier").onchange = fill;
  document.onkeydown = e => {
    if (e.key === "j" || e.key === "ArrowDown" || e.key === "ArrowRight") show(at + 1);
    if (e.key === "k" || e.key === "ArrowUp" || e.key === "ArrowLeft") show(at - 1);
  };
  fill();
}
</script></body></html>
"""


def write_viewer(path: Path, title: str, models: dict[str, list[dict]]) -> Path:
    """cases.html with each model's cases (case_record dicts, in list order)."""
    cases = json.dumps({"models": models}, separators=(",", ":")).replace("</", "<\\/")   # no early </script>
    html = PAGE.replace("__TITLE__", title.replace("&", "&amp;").replace("<", "&lt;")).replace("__CASES__", cases)
    path = Path(path)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(html)
    return path
