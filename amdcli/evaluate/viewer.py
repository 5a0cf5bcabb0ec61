"""report.html: the evaluation report in one self-contained page, the tables and the cases to step through.

The cases are each model's worst targets and a sample of its tail; a case shows every model that predicted it,
side by side (one model against another), with its tail tags: lanes, neighbours, history, ground truth and
every mode (the first ranked in bold, opacity by probability), in the target frame. A list sorted by the chosen
model's minFDE, filtered by tier or tag, beside the panels; j / k or the arrow keys step through it. No server,
no network, no framework: the data is JSON inside the file, drawn as SVG by the script inside it.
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


def mode_record(local: np.ndarray, prob: np.ndarray, min_ade: float, min_fde: float) -> dict:
    """One model's prediction of a case: local [K, T_f, 2] and prob [K] in ranking order, its errors."""
    return {"modes": np.round(local, DECIMALS).tolist(), "prob": np.round(prob, 4).tolist(),
            "min_ade": round(float(min_ade), 2), "min_fde": round(float(min_fde), 2)}


def case_record(samples: SampleSet, row: int, info: dict, by_model: dict[str, dict]) -> dict:
    """One case as the page draws it: the scene of `samples` row `row`, the list's `info` (sample_id, agent,
    tier, tags, why) and each model's mode_record."""
    a = samples.arrays
    lanes = [_xy(lane, m) for lane, m in zip(a["lane_nodes"][row], a["lane_node_mask"][row]) if m.any()]
    nbrs = [_xy(nb, m) for nb, m, ok in zip(a["nbr_hist"][row], a["nbr_hist_mask"][row], a["nbr_mask"][row])
            if ok and m.any()]
    return {**info, "lanes": lanes, "nbrs": nbrs, "hist": _xy(a["target_hist"][row], a["target_hist_mask"][row]),
            "fut": _xy(a["target_fut"][row], a["target_fut_mask"][row]), "by_model": by_model}


PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
body{font:13px system-ui,sans-serif;margin:0}
nav{padding:6px 10px;border-bottom:1px solid #ccc} nav button{margin-right:6px}
#cases{display:flex;height:calc(100vh - 40px)} #tables{padding:10px;display:none}
#side{flex:0 0 auto;max-width:48%;overflow-y:auto;border-right:1px solid #ccc}
table{border-collapse:collapse} td,th{padding:2px 6px;text-align:right;white-space:nowrap}
td:first-child,th:first-child{text-align:left} #tables table{margin-bottom:18px} #tables td,#tables th{border:1px solid #ddd}
tr.case{cursor:pointer} tr.on{background:#ffe9a8}
#main{flex:1;display:flex;flex-direction:column;padding:8px;min-width:0}
#panels{flex:1;display:flex;gap:8px;min-height:0} .panel{flex:1;display:flex;flex-direction:column;min-width:0}
.panel svg{flex:1;width:100%;min-height:0;border:1px solid #eee}
.lane{stroke:#ccc;fill:none}.nbr{stroke:#9467bd;fill:none;opacity:.5}.hist{stroke:#1f77b4;fill:none}
.fut{stroke:#2ca02c;fill:none;stroke-dasharray:6 4}.mode{stroke:#d62728;fill:none}
</style></head><body>
<nav><b>__TITLE__</b> &nbsp; <button id="show-cases">Cases</button><button id="show-tables">Tables</button></nav>
<div id="cases"><div id="side"><div style="padding:6px">
sort by <select id="sort"></select> show <select id="filter"><option value="">all cases</option></select>
<br><small>j / k or the arrow keys: next / previous case</small></div>
<table><thead id="head"></thead><tbody id="rows"></tbody></table></div>
<div id="main"><div id="caption"></div><div id="panels"></div>
<div><small>blue: history, green dashed: ground truth, red: modes (bold: ranked first, opacity by probability),
purple: neighbours, grey: lanes; metres in the target's frame (x along its heading)</small></div></div></div>
<div id="tables"></div>
<script id="data" type="application/json">__DATA__</script>
<script>
"use strict";
const DATA = JSON.parse(document.getElementById("data").textContent);
function path(points, cls, width, opacity) {
  if (!points.length) return "";
  const d = points.map((p, i) => (i ? "L" : "M") + p[0] + " " + (-p[1])).join("");
  return `<path class="${cls}" d="${d}" stroke-width="${width}" opacity="${opacity}"` +
         ` vector-effect="non-scaling-stroke"/>`;
}
function viewBox(c) {   // one frame for every model's panel, so that they compare
  let pts = c.hist.concat(c.fut);
  Object.values(c.by_model).forEach(m => m.modes.forEach(p => { pts = pts.concat(p); }));
  const xs = pts.map(p => p[0]), ys = pts.map(p => -p[1]);
  const lo = [Math.min(...xs), Math.min(...ys)], hi = [Math.max(...xs), Math.max(...ys)];
  const half = Math.max(Math.max(hi[0] - lo[0], hi[1] - lo[1]) / 2 + 1.5, 3);
  const cx = (lo[0] + hi[0]) / 2, cy = (lo[1] + hi[1]) / 2;
  return `${cx - half} ${cy - half} ${2 * half} ${2 * half}`;
}
function svgFor(c, model) {
  const m = c.by_model[model], top = Math.max(...m.prob);
  let body = c.lanes.map(l => path(l, "lane", 1, 1)).join("") + c.nbrs.map(n => path(n, "nbr", 1, 1)).join("");
  for (let j = m.modes.length - 1; j >= 0; j--)
    body += path(m.modes[j], "mode", j ? 1 : 3, j ? 0.25 + 0.6 * m.prob[j] / top : 1);
  body += path(c.hist, "hist", 2, 1) + path(c.fut, "fut", 2, 1);
  return `<svg xmlns="http://www.w3.org/2000/svg" viewBox="${viewBox(c)}">${body}</svg>`;
}
function tablesHtml() {
  const esc = s => String(s).replace(/&/g, "&amp;").replace(/</g, "&lt;");
  return DATA.tables.map(t => `<h3>${esc(t.title)}</h3><table><tr>${t.columns.map(c => `<th>${esc(c)}</th>`).join("")}` +
    `</tr>${t.rows.map(r => `<tr>${r.map(v => `<td>${esc(v)}</td>`).join("")}</tr>`).join("")}</table>` +
    (t.note ? `<p><i>${esc(t.note)}</i></p>` : "")).join("");
}
let shown = [], at = 0;
function show(i) {
  if (!shown.length) return;
  at = (i + shown.length) % shown.length;
  const c = shown[at];
  document.getElementById("panels").innerHTML = Object.keys(c.by_model).map(m =>
    `<div class="panel"><div><b>${m}</b>: minADE ${c.by_model[m].min_ade} m, minFDE ${c.by_model[m].min_fde} m, ` +
    `first mode p = ${c.by_model[m].prob[0]}</div>${svgFor(c, m)}</div>`).join("");
  document.getElementById("caption").textContent = `${c.sample_id} (agent ${c.agent}): ${c.why.join("; ")}` +
    (c.tags.length ? `; tags: ${c.tags.join(", ")}` : "");
  document.querySelectorAll("tr.case").forEach((r, k) => r.classList.toggle("on", k === at));
}
function fill() {
  const by = document.getElementById("sort").value, only = document.getElementById("filter").value;
  const fde = c => (c.by_model[by] ? c.by_model[by].min_fde : -1);
  shown = DATA.cases.filter(c => !only || c.tier === only || c.tags.includes(only)).sort((a, b) => fde(b) - fde(a));
  document.getElementById("head").innerHTML = "<tr><th>sample</th><th>tier</th>" +
    DATA.models.map(m => `<th>minFDE ${m}</th>`).join("") + "</tr>";
  document.getElementById("rows").innerHTML = shown.map((c, k) =>
    `<tr class="case" data-k="${k}"><td>${c.sample_id}</td><td>${c.tier}</td>` +
    DATA.models.map(m => `<td>${c.by_model[m] ? c.by_model[m].min_fde : ""}</td>`).join("") + "</tr>").join("");
  document.querySelectorAll("tr.case").forEach(r => r.onclick = () => show(+r.dataset.k));
  show(0);
}
function tab(cases) {
  document.getElementById("cases").style.display = cases ? "flex" : "none";
  document.getElementById("tables").style.display = cases ? "none" : "block";
}
if (typeof document !== "undefined" && document.getElementById("sort")) {
  const tags = new Set();
  DATA.cases.forEach(c => { if (c.tier) tags.add(c.tier); c.tags.forEach(t => tags.add(t)); });
  document.getElementById("sort").innerHTML = DATA.models.map(m => `<option>${m}</option>`).join("");
  document.getElementById("filter").innerHTML += [...tags].sort().map(t => `<option>${t}</option>`).join("");
  document.getElementById("sort").onchange = fill;
  document.getElementById("filter").onchange = fill;
  document.getElementById("show-cases").onclick = () => tab(true);
  document.getElementById("show-tables").onclick = () => tab(false);
  document.getElementById("tables").innerHTML = tablesHtml();
  document.onkeydown = e => {
    if (e.key === "j" || e.key === "ArrowDown" || e.key === "ArrowRight") show(at + 1);
    if (e.key === "k" || e.key === "ArrowUp" || e.key === "ArrowLeft") show(at - 1);
  };
  fill();
}
</script></body></html>
"""


def write_viewer(path: Path, title: str, models: list[str], cases: list[dict], tables: list[dict]) -> Path:
    """report.html: `cases` (case_record dicts), the `models` they compare and the report's `tables`
    ({title, columns, rows, note})."""
    data = json.dumps({"models": models, "cases": cases, "tables": tables}, separators=(",", ":"), default=str)
    data = data.replace("</", "<\\/")                                           # no early </script>
    html = PAGE.replace("__TITLE__", title.replace("&", "&amp;").replace("<", "&lt;")).replace("__DATA__", data)
    path = Path(path)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(html)
    return path
