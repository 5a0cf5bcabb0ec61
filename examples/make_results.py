"""Build docs/results.md from what examples/reproduce.sh and examples/ablations.sh wrote.

Every measured figure comes from a file those scripts wrote: the report.json of `amd evaluate`, the metrics.csv
and config.toml of `amd train`, timings.tsv (each command and its wall time) and the output of
benchmarks/predict.py. The paper's figures come from examples/paper_tables.json (transcribed from the paper)
and always sit in their own, labelled column. A part that has not been run yet is marked "not yet run".

    .venv/bin/python examples/make_results.py --eth-ucy /tmp/amd-results/eth-ucy \
        --nuscenes /tmp/amd-results/nuscenes --out docs/results.md
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import platform
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENES = ("eth", "hotel", "univ", "zara1", "zara2")
ERROR_SUBSETS = [("Top 1%", "top_1pct"), ("Top 2%", "top_2pct"), ("Top 3%", "top_3pct"), ("Top 4%", "top_4pct"),
                 ("Top 5%", "top_5pct"), ("Rest", "rest"), ("All", "all")]
RISK_SUBSETS = [("Risk Top 1%", "risk_top_1pct"), ("Risk Top 2%", "risk_top_2pct"),
                ("Risk Top 3%", "risk_top_3pct"), ("All", "all")]
STATE_SUBSETS = [("RA", "rapid_acceleration"), ("RD", "rapid_deceleration"), ("SLC", "sharp_lane_change"),
                 ("ST", "sharp_turn"), ("Normal", "normal"), ("All", "all")]
ABLATION_ORDER = [("A", "base"), ("B", "noTA"), ("C", "noMoCo"), ("D", "noIC"), ("E", "noDCL"), ("F", "full")]
ABLATION_COMPONENTS = {"base": "× × × ×", "noTA": "× ✓ ✓ ✓", "noMoCo": "✓ × ✓ ✓", "noIC": "✓ ✓ × ✓",
                       "noDCL": "✓ ✓ ✓ ×", "full": "✓ ✓ ✓ ✓"}
NOT_RUN = "not yet run"
EMPTY = {"n": 0}                # a subset the evaluated part has no sample of: "-"


# ----------------------------------------------------------------------------------------------- inputs

@dataclass
class Report:
    """One report.json of `amd evaluate`: records by (model, part, horizon, k, subset)."""

    path: Path
    records: dict = field(default_factory=dict)
    inputs: list = field(default_factory=list)

    @classmethod
    def load(cls, path: Path) -> "Report | None":
        if not path.is_file():
            return None
        data = json.loads(path.read_text())
        recs = {(r["model"], r["part"], round(float(r["horizon_s"]), 6), int(r["k"]), r["subset"]): r
                for r in data["records"]}
        return cls(path, recs, data["inputs"])

    def k_of(self, model: str) -> int:
        return max(int(i["num_modes"]) for i in self.inputs if i["model"] == model)

    def has(self, model: str) -> bool:
        return any(i["model"] == model for i in self.inputs)

    def get(self, model: str, part: str, horizon: float, subset: str, k: int | None = None) -> dict | None:
        if not self.has(model):
            return None
        k = self.k_of(model) if k is None else min(k, self.k_of(model))
        r = self.records.get((model, part, round(horizon, 6), k, subset))
        if r is None:
            return None
        if not r["n"] or r["minADE"] is None:
            return EMPTY
        return r

    def model_for_ablation(self, ablation: str) -> str | None:
        for i in self.inputs:
            meta = i.get("meta") or {}
            if i["model"] not in ("cv", "kalman") and (meta.get("ablation") or "full") == ablation:
                return i["model"]
        return None

    def samples(self, model: str, part: str) -> int:
        return sum(int(i["samples"]) for i in self.inputs if i["model"] == model and i["part"] == part)


def read_timings(out: Path | None) -> list[tuple[str, float, str]]:
    path = out / "timings.tsv" if out else None
    if not path or not path.is_file():
        return []
    rows = []
    for line in path.read_text().splitlines():
        name, seconds, cmd = line.split("\t", 2)
        rows.append((name, float(seconds), cmd))
    return rows


def read_metrics(run: Path) -> list[dict]:
    path = run / "metrics.csv"
    if not path.is_file():
        return []
    with path.open() as f:
        return [{k: float(v) if v not in ("", None) else math.nan for k, v in row.items()} for row in csv.DictReader(f)]


def read_config(run: Path) -> dict:
    path = run / "config.toml"
    return tomllib.loads(path.read_text()) if path.is_file() else {}


def read_json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


def parse_benchmark(path: Path | None) -> dict:
    """AMD and CV latency / throughput at one torch thread from benchmarks/predict.py's output."""
    if not path or not path.is_file():
        return {}
    text = path.read_text()
    out = {"text": text}
    head = re.search(r"predict: (.*)", text)
    out["setup"] = head.group(1).strip() if head else ""
    for name in ("AMD", "CV"):
        m = re.search(rf"{name}\s+latency median ([\d.]+) ms\s+p95 ([\d.]+) ms\s+throughput ([\d,]+) scenes/s", text)
        if m:
            out[name] = {"median_ms": float(m.group(1)), "p95_ms": float(m.group(2)),
                         "throughput": float(m.group(3).replace(",", ""))}
    return out


# ----------------------------------------------------------------------------------------------- formatting

def pair(r: dict | None) -> str:
    if r is None:
        return NOT_RUN
    return "-" if not r.get("n", 1) else f"{r['minADE']:.2f}/{r['minFDE']:.2f}"


def ppair(p) -> str:
    return "-" if p is None else f"{p[0]:.2f}/{p[1]:.2f}"


def val(r: dict | None, metric: str) -> str:
    if r is None:
        return NOT_RUN
    return "-" if r.get(metric) is None else f"{r[metric]:.2f}"


def table(columns: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def mean_pair(rs: list[dict | None]) -> dict | None:
    if not rs or any(r is None for r in rs):
        return None
    if any(not r.get("n", 1) for r in rs):
        return EMPTY
    return {"minADE": sum(r["minADE"] for r in rs) / len(rs), "minFDE": sum(r["minFDE"] for r in rs) / len(rs)}


def fmt_s(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 90 else f"{seconds:.0f} s"


# ----------------------------------------------------------------------------------------------- sections

class Builder:
    def __init__(self, args):
        self.paper = json.loads(Path(args.paper).read_text())
        self.eth_dir = Path(args.eth_ucy) if args.eth_ucy else None
        self.nus_dir = Path(args.nuscenes) if args.nuscenes else None
        self.abl_dir = Path(args.ablations) if args.ablations else (
            self.eth_dir / "ablations" / args.ablation_split if self.eth_dir else None)
        self.eth = Report.load(self.eth_dir / "report" / "report.json") if self.eth_dir else None
        self.nus = Report.load(self.nus_dir / "report" / "report.json") if self.nus_dir else None
        self.abl = Report.load(self.abl_dir / "report" / "report.json") if self.abl_dir else None
        self.eth_h = self._horizon(self.eth, 4.8)
        self.out = Path(args.out)

    @staticmethod
    def _horizon(rep: Report | None, default: float) -> float:
        if rep is None:
            return default
        return max(k[2] for k in rep.records)

    def eth_scene(self, model: str, scene: str, subset: str = "all") -> dict | None:
        return self.eth.get(model, f"{scene}/test", self.eth_h, subset) if self.eth else None

    # --- Table 5
    def table5(self) -> str:
        p = self.paper["table5"]
        rows = []
        for scene in SCENES + ("avg",):
            if scene == "avg":
                cells = [mean_pair([self.eth_scene(m, s) for s in SCENES]) for m in ("amd", "cv", "kalman")]
            else:
                cells = [self.eth_scene(m, scene) for m in ("amd", "cv", "kalman")]
            rows.append([scene.upper() if scene != "avg" else "AVG", pair(cells[0]), ppair(p[scene]),
                         pair(cells[1]), pair(cells[2])])
        k = self.eth.k_of("amd") if self.eth and self.eth.has("amd") else 20
        return ("## Table 5: ETH/UCY, all samples per scene (minADE/minFDE at 4.8 s)\n\n"
                f"AMD: best of its K = {k} modes (minADE{k}/minFDE{k}); CV and Kalman predict one trajectory. "
                "AVG = mean of the five scenes.\n\n" +
                table(["scene", "AMD (ours)", "AMD (paper)", "CV (ours)", "Kalman (ours)"], rows))

    # --- Table 1
    def table1(self) -> str:
        p = self.paper["table1"]
        eth_rows = []
        for i, (label, col) in enumerate(ERROR_SUBSETS):
            cells = [mean_pair([self.eth_scene(m, s, col) for s in SCENES]) for m in ("amd", "cv", "kalman")]
            eth_rows.append([label, pair(cells[0]), ppair(p["eth-ucy"][i]), pair(cells[1]), pair(cells[2])])
        nus_rows = []
        for i, (label, col) in enumerate(ERROR_SUBSETS):
            cells = [self.nus.get(m, "val", 2.0, col) if self.nus else None for m in ("amd", "cv", "kalman")]
            nus_rows.append([label, pair(cells[0]), ppair(p["nuscenes"][i]), pair(cells[1]), pair(cells[2])])
        cols = ["subset", "AMD (ours)", "AMD (paper)", "CV (ours)", "Kalman (ours)"]
        return ("## Table 1: long tail by prediction error (minADE/minFDE)\n\n"
                "Top k% = the k% of samples with the largest Kalman-filter FDE (`amd label-tail`), per test part; "
                "Rest = all but the Top 5%. Best of each model's K modes.\n\n"
                "**ETH/UCY** at 4.8 s, mean over the five scenes (as the paper: its Table 1 'All' equals its Table 5 "
                "AVG):\n\n" + table(cols, eth_rows) +
                "\n**nuScenes** val at 2 s (the paper's Table 1 horizon; Top k% ranked by the Kalman FDE at 2 s):\n\n"
                + table(cols, nus_rows))

    # --- Tables 2 and 3
    def _horizon_table(self, key: str, subsets, title: str) -> str:
        p = self.paper[key]
        rows = []
        for h in ("2", "4", "6"):
            for i, (label, col) in enumerate(subsets):
                cells = [self.nus.get(m, "val", float(h), col) if self.nus else None for m in ("amd", "cv", "kalman")]
                n = cells[0]["n"] if cells[0] else (cells[1]["n"] if cells[1] else "")
                rows.append([h, label, n, pair(cells[0]), ppair(p[h][i]), pair(cells[1]), pair(cells[2])])
        return (f"## {title}\n\n" +
                table(["horizon (s)", "subset", "samples", "AMD (ours)", "AMD (paper)", "CV (ours)", "Kalman (ours)"],
                      rows))

    def table2(self) -> str:
        return self._horizon_table("table2", RISK_SUBSETS, "Table 2: nuScenes val, risk (lowest time-to-collision) "
                                                           "subsets (minADE/minFDE)")

    def table3(self) -> str:
        return self._horizon_table("table3", STATE_SUBSETS, "Table 3: nuScenes val, vehicle-state subsets "
                                                            "(minADE/minFDE)")

    # --- Table 4
    def table4(self) -> str:
        p = self.paper["table4"]
        rows = []
        for label, metric, k in (("minADE_5", "minADE", 5), ("minADE_10", "minADE", 10), ("minFDE_1", "minFDE", 1),
                                 ("MR_5", "MR", 5)):
            cells = [self.nus.get(m, "val", 6.0, "all", k) if self.nus else None for m in ("amd", "cv", "kalman")]
            rows.append([label, val(cells[0], metric), f"{p[label]:.2f}", val(cells[1], metric), val(cells[2], metric)])
        n = self.nus.samples("amd", "val") if self.nus and self.nus.has("amd") else NOT_RUN
        return ("## Table 4: nuScenes val, all samples at 6 s\n\n"
                f"Samples: {n}. MR_5: all of the 5 most probable modes miss (max point-wise error > 2 m), as "
                "nuscenes-devkit. A one-mode baseline's minADE_5 is its ADE.\n\n" +
                table(["metric", "AMD (ours)", "AMD (paper)", "CV (ours)", "Kalman (ours)"], rows))

    # --- Table 6
    def table6(self) -> str:
        p = self.paper["table6"]
        split = self.abl_dir.name if self.abl_dir else "?"
        h = self._horizon(self.abl, 4.8)
        cols = ["model", "TA MoCo IC DCL"]
        for label, _ in ERROR_SUBSETS:
            cols += [f"{label} (ours)", f"{label} (paper)"]
        rows = []
        for letter, ablation in ABLATION_ORDER:
            model = self.abl.model_for_ablation(ablation) if self.abl else None
            row = [f"{letter} {ablation}", ABLATION_COMPONENTS[ablation]]
            for i, (_, col) in enumerate(ERROR_SUBSETS):
                r = self.abl.get(model, f"{split}/test", h, col) if model else None
                row += [pair(r), ppair(p[letter][i])]
            rows.append(row)
        for base in ("cv", "kalman"):
            if self.abl and self.abl.has(base):
                row = [f"{base.upper() if base == 'cv' else 'Kalman'} (ours)", "-"]
                for _, col in ERROR_SUBSETS:
                    row += [pair(self.abl.get(base, f"{split}/test", h, col)), "-"]
                rows.append(row)
        sched = read_json(self.abl_dir / "schedule.json") if self.abl_dir else {}
        s = (f"{sched['epochs']} epochs x {sched['limit_train']} training samples, seed {sched['seed']}, for every "
             "variant" if sched else NOT_RUN)
        return ("## Table 6: ablations (minADE/minFDE, best of 20)\n\n"
                f"Ours: ETH/UCY {split} (train {split}/train, best.pt on {split}/val, report on {split}/test, "
                f"{h:g} s), the same schedule for each variant ({s}). The paper's ablation is on nuScenes at 2 s, so "
                "its column is a different data set: compare the ordering of the variants, not the values.\n\n"
                + table(cols, rows))

    # --- Table 7
    def table7(self) -> str:
        p = self.paper["table7"]
        bench = parse_benchmark(self.nus_dir / "benchmark_predict.txt" if self.nus_dir else None)
        rows = [[name, f"{ms:g}", "paper (GPU)"] for name, ms in p.items() if not name.startswith("_")]
        if "AMD" in bench:
            a, c = bench["AMD"], bench["CV"]
            rows.append(["AMD (ours), batch 1", f"{a['median_ms']:.2f} (p95 {a['p95_ms']:.2f})",
                         "this CPU, 1 thread"])
            rows.append(["AMD (ours), batched", f"{1000 / a['throughput']:.3f} per scene "
                                                 f"({a['throughput']:,.0f} scenes/s)", "this CPU, 1 thread"])
            rows.append(["CV (ours), batch 1", f"{c['median_ms']:.3f}", "this CPU, 1 thread"])
        else:
            rows.append(["AMD (ours)", NOT_RUN, "this CPU"])
        real = [t for t in read_timings(self.nus_dir) if t[0] == "predict amd val"]
        n = self.nus.samples("amd", "val") if self.nus and self.nus.has("amd") else 0
        if real and n:
            rows.append(["`amd predict` on nuScenes val, whole command", f"{1000 * real[-1][1] / n:.2f} per scene "
                         f"({n} scenes in {real[-1][1]:.0f} s incl. start-up and I/O)", "this CPU, 1 thread"])
        setup = bench.get("setup", "")
        return ("## Table 7: inference time per scene\n\n"
                "Ours: `benchmarks/predict.py --threads 1` (run by `examples/reproduce.sh nuscenes`) on synthetic "
                f"nuScenes-sized scenes ({setup or 'default ModelConfig, K = 10'}), on this shared 2-core CPU. "
                "The paper's figures are GPU times.\n\n" + table(["model", "ms per scene", "where"], rows))

    # --- learning curve and schedule
    def curve_figure(self) -> str:
        """docs/results-learning-curve.png: val minADE20/minFDE20 against epoch per ETH/UCY split."""
        curves = {s: read_metrics(self.eth_dir / "runs" / s) for s in SCENES} if self.eth_dir else {}
        curves = {s: c for s, c in curves.items() if c}
        if not curves:
            return ""
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
        for (metric, idx), ax in zip((("val_min_ade", 0), ("val_min_fde", 1)), axes):
            for i, (s, c) in enumerate(curves.items()):
                ax.plot([r["epoch"] for r in c], [r[metric] for r in c], "o-", color=f"C{i}", label=f"{s} (ours, val)")
            ax.set_xlabel("epoch")
            ax.xaxis.get_major_locator().set_params(integer=True)
            ax.set_ylabel(("minADE20" if idx == 0 else "minFDE20") + " (m)")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        fig.suptitle("ETH/UCY learning curves: each split's val part after every epoch (metrics.csv); val scenes "
                     "differ from the test scene", fontsize=9)
        fig.tight_layout()
        path = self.out.parent / (self.out.stem + "-learning-curve.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return f"\n![learning curve]({path.name})\n"

    def learning_curve(self) -> str:
        parts = ["## Learning curve: where the remaining gap comes from\n"]
        if self.eth_dir:
            curves = {s: read_metrics(self.eth_dir / "runs" / s) for s in SCENES}
            n = max((len(c) for c in curves.values()), default=0)
            if n:
                rows = [[e + 1] + [f"{c[e]['val_min_ade']:.3f}/{c[e]['val_min_fde']:.3f}" if e < len(c) else "-"
                                   for c in curves.values()] for e in range(n)]
                limit = read_config(self.eth_dir / "runs" / next(s for s in curves if curves[s]))["data"]["limit_val"]
                parts.append(f"ETH/UCY: minADE20/minFDE20 on {limit or 'all'} evenly spaced samples of each split's "
                             "val part after every epoch (`metrics.csv` of each run, columns val_min_ade / "
                             "val_min_fde). The val part holds held-out windows of the training scenes, not the "
                             "left-out test scene, so its errors are lower than Table 5's test figures; what it "
                             "shows is the trend:\n\n" + table(["epoch"] + [s.upper() for s in curves], rows) +
                             self.curve_figure())
                gains = []
                for s, c in curves.items():
                    if len(c) >= 2:
                        gains.append((s, c[-2]["val_min_ade"] - c[-1]["val_min_ade"], c[0]["val_min_ade"],
                                      c[-1]["val_min_ade"]))
                if gains:
                    text = "; ".join(f"{s}: {a0:.3f} → {a1:.3f} (last epoch {-g:+.3f})" for s, g, a0, a1 in gains)
                    still = sum(g > 0 for _, g, _, _ in gains)
                    parts.append(f"\nFirst → last epoch val minADE: {text}. In {still} of {len(gains)} splits the "
                                 "last epoch still improved on the one before.\n")
        if self.nus_dir:
            c = read_metrics(self.nus_dir / "runs" / "nuscenes")
            if c:
                rows = [[int(r["epoch"]), f"{r['total']:.3f}", f"{r['target']:.3f}", f"{r['reg']:.3f}",
                         f"{r['samples_per_s']:.0f}"] for r in c]
                parts.append("\nnuScenes (no validation part: val is the test set): training loss per epoch "
                             "(`metrics.csv`: total, L_target = winner's ADE in m, L_reg):\n\n" +
                             table(["epoch", "total", "L_target", "L_reg", "samples/s"], rows))
        if len(parts) == 1:
            parts.append(NOT_RUN + "\n")
        return "\n".join(parts)

    def _run_dirs(self) -> list[Path]:
        dirs = [self.eth_dir / "runs" / s for s in SCENES] if self.eth_dir else []
        dirs += [self.nus_dir / "runs" / "nuscenes"] if self.nus_dir else []
        return dirs + ([self.abl_dir / a for _, a in ABLATION_ORDER] if self.abl_dir else [])

    def schedule(self) -> str:
        lines = ["## Schedule, wall time, seeds\n"]
        rows = []
        timings = {}
        for d in (self.eth_dir, self.nus_dir):
            for name, seconds, cmd in read_timings(d):
                timings.setdefault(name, []).append((seconds, cmd))
        abl_label = f"ablations ({self.abl_dir.name})" if self.abl_dir else "ablations"
        for label, d, runs in (("ETH/UCY", self.eth_dir, [(s, f"train {s}") for s in SCENES]),
                               ("nuScenes", self.nus_dir, [("nuscenes", "train nuscenes")]),
                               (abl_label, self.abl_dir, [(a, f"ablation {a}") for _, a in ABLATION_ORDER])):
            if not d:
                continue
            for name, step in runs:
                run = d / name if label == abl_label else d / "runs" / name
                cfg, met = read_config(run), read_metrics(run)
                if not cfg:
                    rows.append([label, name, NOT_RUN, "", "", "", "", "", ""])
                    continue
                m = cfg.get("model", {})
                cmds = timings.get(step, [])
                sessions = ", ".join(re.search(r"--epochs (\d+)", c).group(1) + (" (--resume)" if "--resume" in c else "")
                                     for _, c in cmds) or "-"
                rows.append([label, name, f"{len(met)} / {cfg['epochs']}", sessions,
                             cfg["data"]["limit_train"] or "all", f"D={m.get('hidden_dim')}, K={m.get('num_modes')}",
                             cfg["seed"], f"{met[-1]['samples_per_s']:.0f}" if met else "-",
                             fmt_s(sum(t for t, _ in cmds)) if cmds else "-"])
        lines.append(table(["runs", "run", "epochs done / planned", "train commands (--epochs)", "training samples",
                            "model", "seed", "samples/s (last epoch)", "wall time of the train commands"], rows))
        first = next((read_config(r) for r in self._run_dirs() if read_config(r)), None)
        if first:
            o, lo, c = first["optim"], first["loss"], first["contrastive"]
            lines.append(f"\nEvery run: batch {first['batch_size']}, AdamW lr {o['lr']:g} ({o['warmup_steps']} warm-up "
                         f"steps, cosine to {o['min_lr_ratio']:.0%}), one torch thread, loss weights γ1 = "
                         f"{lo['gamma1']:g}, γ2 = {lo['gamma2']:g}, λ1 = {lo['lambda1']:g}, λ2 = {lo['lambda2']:g} and "
                         f"momenta {c['m_early']:g} / {c['m_mid']:g} / {c['m_late']:g} (the paper's), queue "
                         f"{c['queue_size']}, {c['n_clusters']} clusters; the resolved config is each run's "
                         "`config.toml`. The paper trains to convergence on an RTX 3090 (its schedule is in an "
                         "appendix we do not have); ours is a few epochs on a subset of each training part (evenly "
                         "spaced windows, `data.limit_train`), on a 2-core CPU shared with other jobs: far shorter "
                         "than the paper's. `amd train --resume` continues a run: re-run the script with a larger "
                         "`--epochs` (a resumed run re-spreads its cosine schedule over the new total).\n")
        steps = []
        for d in (self.eth_dir, self.nus_dir):
            for name, seconds, cmd in read_timings(d):
                steps.append([name, fmt_s(seconds), f"`{cmd}`"])
        if steps:
            lines.append("\nEvery command the scripts ran, with its wall time (`timings.tsv`):\n\n" +
                         table(["step", "wall time", "command"], steps))
        return "\n".join(lines)

    # --- headline and discussion
    def headline(self) -> dict:
        h = {}
        if self.eth:
            h["eth_avg"] = {m: mean_pair([self.eth_scene(m, s) for s in SCENES]) for m in ("amd", "cv", "kalman")}
            h["eth_top1"] = {m: mean_pair([self.eth_scene(m, s, "top_1pct") for s in SCENES])
                             for m in ("amd", "cv", "kalman")}
        if self.nus:
            h["nus"] = {m: {k: self.nus.get(m, "val", 6.0, "all", kk) for k, kk in (("5", 5), ("10", 10), ("1", 1))}
                        for m in ("amd", "cv", "kalman")}
        return h

    def summary(self) -> str:
        h = self.headline()
        rows = []
        pe = self.paper
        if "eth_avg" in h:
            rows.append(["ETH/UCY AVG minADE20/minFDE20", pair(h["eth_avg"]["amd"]), ppair(pe["table5"]["avg"]),
                         pair(h["eth_avg"]["cv"]), pair(h["eth_avg"]["kalman"])])
            rows.append(["ETH/UCY Top 1% (mean of scenes)", pair(h["eth_top1"]["amd"]),
                         ppair(pe["table1"]["eth-ucy"][0]), pair(h["eth_top1"]["cv"]), pair(h["eth_top1"]["kalman"])])
        else:
            rows.append(["ETH/UCY", NOT_RUN, ppair(pe["table5"]["avg"]), NOT_RUN, NOT_RUN])
        if "nus" in h:
            n = h["nus"]
            for label, k, metric, key in (("nuScenes minADE5 (6 s)", "5", "minADE", "minADE_5"),
                                          ("nuScenes minADE10 (6 s)", "10", "minADE", "minADE_10"),
                                          ("nuScenes minFDE1 (6 s)", "1", "minFDE", "minFDE_1"),
                                          ("nuScenes MR5 (6 s)", "5", "MR", "MR_5")):
                rows.append([label, val(n["amd"][k], metric), f"{pe['table4'][key]:.2f}", val(n["cv"][k], metric),
                             val(n["kalman"][k], metric)])
        else:
            rows.append(["nuScenes", NOT_RUN, "", NOT_RUN, NOT_RUN])
        return ("## Headline\n\n" + table(["", "AMD (ours)", "AMD (paper)", "CV (ours)", "Kalman (ours)"], rows))

    def matches(self) -> list[str]:
        """Cells of Tables 1, 4 and 5 where our AMD is at least as good as the paper's (both metrics of a pair)."""
        found = []
        for scene in SCENES:
            r, p = self.eth_scene("amd", scene), self.paper["table5"][scene]
            if r and r.get("n") and r["minADE"] <= p[0] and r["minFDE"] <= p[1]:
                found.append(f"Table 5 {scene}")
        for i, (label, col) in enumerate(ERROR_SUBSETS):
            r = mean_pair([self.eth_scene("amd", s, col) for s in SCENES])
            p = self.paper["table1"]["eth-ucy"][i]
            if r and r.get("n", 1) and r["minADE"] <= p[0] and r["minFDE"] <= p[1]:
                found.append(f"Table 1 ETH/UCY {label}")
            r = self.nus.get("amd", "val", 2.0, col) if self.nus else None
            p = self.paper["table1"]["nuscenes"][i]
            if r and r.get("n") and r["minADE"] <= p[0] and r["minFDE"] <= p[1]:
                found.append(f"Table 1 nuScenes {label}")
        if self.nus:
            for key, metric, k in (("minADE_5", "minADE", 5), ("minADE_10", "minADE", 10), ("minFDE_1", "minFDE", 1),
                                   ("MR_5", "MR", 5)):
                r = self.nus.get("amd", "val", 6.0, "all", k)
                if r and r.get("n") and r[metric] <= self.paper["table4"][key]:
                    found.append(f"Table 4 {key}")
        return found

    def curve_trend(self) -> tuple[int, int]:
        """(splits whose last epoch still lowered val minADE, splits with at least two epochs)."""
        still = total = 0
        for s in SCENES:
            c = read_metrics(self.eth_dir / "runs" / s) if self.eth_dir else []
            if len(c) >= 2:
                total += 1
                still += c[-1]["val_min_ade"] < c[-2]["val_min_ade"]
        return still, total

    def discussion(self) -> str:
        h = self.headline()
        out = ["## Discussion\n"]
        found = self.matches()
        out.append("- **Where we match or beat the paper**: " + (", ".join(found) if found else
                   "nowhere in Tables 1, 4 and 5 (both minADE and minFDE at least as good)") + ".")
        if "eth_avg" in h and h["eth_avg"]["amd"]:
            a, c, p = h["eth_avg"]["amd"], h["eth_avg"]["cv"], self.paper["table5"]["avg"]
            t, tc, tp = h["eth_top1"]["amd"], h["eth_top1"]["cv"], self.paper["table1"]["eth-ucy"][0]
            out.append(f"- **ETH/UCY, all samples**: our AMD averages {a['minADE']:.2f}/{a['minFDE']:.2f} m "
                       f"(best of 20), {a['minADE'] / c['minADE']:.2f}x / {a['minFDE'] / c['minFDE']:.2f}x the "
                       f"one-mode constant-velocity baseline of the same run ({c['minADE']:.2f}/{c['minFDE']:.2f}), "
                       f"and {a['minADE'] / p[0]:.1f}x / {a['minFDE'] / p[1]:.1f}x the paper's {p[0]:.2f}/{p[1]:.2f}.")
            better = [s for s in SCENES if self.eth_scene("amd", s) and self.eth_scene("cv", s)
                      and self.eth_scene("amd", s)["minFDE"] < self.eth_scene("cv", s)["minFDE"]]
            out.append(f"- AMD (best of 20) beats one-mode CV on minFDE in {len(better)} of 5 scenes "
                       f"({', '.join(better) or 'none'}).")
            if t and t.get("n", 1) and tc:
                out.append(f"- **Long tail (ETH/UCY Top 1%)**: {t['minADE']:.2f}/{t['minFDE']:.2f} against CV "
                           f"{tc['minADE']:.2f}/{tc['minFDE']:.2f} and the paper's {tp[0]:.2f}/{tp[1]:.2f} "
                           f"({t['minFDE'] / tp[1]:.1f}x the paper's minFDE, against {a['minFDE'] / p[1]:.1f}x on all "
                           "samples). The Top k% are the samples a constant-velocity Kalman filter gets most wrong: "
                           f"there AMD's minFDE is {tc['minFDE'] - t['minFDE']:.2f} m below CV's "
                           f"({t['minFDE'] / tc['minFDE']:.2f}x), on all samples {c['minFDE'] - a['minFDE']:.2f} m "
                           f"({a['minFDE'] / c['minFDE']:.2f}x).")
        else:
            out.append("- ETH/UCY: " + NOT_RUN + ".")
        if "nus" in h and h["nus"]["amd"]["5"]:
            n, p = h["nus"], self.paper["table4"]
            out.append(f"- **nuScenes**: minADE5 {n['amd']['5']['minADE']:.2f} (paper {p['minADE_5']:.2f}, CV "
                       f"{n['cv']['5']['minADE']:.2f}), minADE10 {n['amd']['10']['minADE']:.2f} (paper "
                       f"{p['minADE_10']:.2f}), minFDE1 {n['amd']['1']['minFDE']:.2f} (paper {p['minFDE_1']:.2f}, CV "
                       f"{n['cv']['1']['minFDE']:.2f}), MR5 {n['amd']['5']['MR']:.2f} (paper {p['MR_5']:.2f}, CV "
                       f"{n['cv']['5']['MR']:.2f}).")
            t1 = self.nus.get("amd", "val", 2.0, "top_1pct")
            c1 = self.nus.get("cv", "val", 2.0, "top_1pct")
            if t1 and t1.get("n") and c1:
                out.append(f"- nuScenes Top 1% at 2 s: {pair(t1)} (paper {ppair(self.paper['table1']['nuscenes'][0])}, "
                           f"CV {pair(c1)}).")
        else:
            out.append("- nuScenes: " + NOT_RUN + ".")
        bench = parse_benchmark(self.nus_dir / "benchmark_predict.txt" if self.nus_dir else None)
        if "AMD" in bench:
            out.append(f"- **Inference time**: {bench['AMD']['median_ms']:.2f} ms per scene at batch 1 on one CPU "
                       f"thread, {bench['AMD']['median_ms'] / bench['CV']['median_ms']:.0f}x the constant-velocity "
                       f"baseline of the same run, against the paper's {self.paper['table7']['AMD']} ms on an RTX "
                       "3090. Not a like-for-like comparison: our model is the small CPU configuration "
                       f"({bench.get('setup', '').split('K=10, ')[-1] or 'see Table 7'}), on synthetic scenes, and "
                       "the paper's model size and batch are not given.")
        if self.abl:
            split = self.abl_dir.name
            hz = self._horizon(self.abl, 4.8)
            res = {a: self.abl.get(self.abl.model_for_ablation(a), f"{split}/test", hz, "all")
                   for _, a in ABLATION_ORDER if self.abl.model_for_ablation(a)}
            top = {a: self.abl.get(self.abl.model_for_ablation(a), f"{split}/test", hz, "top_1pct") for a in res}
            if len(res) >= 2:
                lo, hi = min(r["minFDE"] for r in res.values()), max(r["minFDE"] for r in res.values())
                best_all = min(res, key=lambda a: res[a]["minFDE"])
                best_top = min(top, key=lambda a: top[a]["minFDE"])
                out.append(f"- **Ablations ({split})**: all-sample minFDE20 ranges {lo:.2f}-{hi:.2f} m over the "
                           f"{len(res)} variants; lowest on all samples: {best_all}, on the Top 1%: {best_top} "
                           "(paper, on nuScenes: F, the full model, on both). One seed and a short schedule per "
                           "variant: differences of a few centimetres are within seed-to-seed variation, which we "
                           "did not measure.")
        still, total = self.curve_trend()
        if not total:
            curve = "the learning curve is not yet measured"
        elif still:
            curve = (f"in {still} of {total} ETH/UCY splits the last epoch still lowered the validation error, so "
                     "those runs stopped before convergence")
        else:
            curve = f"in none of the {total} ETH/UCY splits did the last epoch still lower the validation error"
        cfg = next((read_config(self.eth_dir / "runs" / s) for s in SCENES
                    if self.eth_dir and read_config(self.eth_dir / "runs" / s)), {})
        m = cfg.get("model", {"hidden_dim": 64, "encoder_layers": 1, "scene_layers": 1})
        out.append(f"- **What limits it**: (1) the schedule: a few epochs on a subset of each training part on a "
                   f"shared 2-core CPU, against the paper's full training on a GPU; {curve}. (2) Model size: "
                   f"D = {m.get('hidden_dim')}, {m.get('encoder_layers')} Transformer and {m.get('scene_layers')} "
                   "scene-interaction layer(s) "
                   "(our defaults for the CPU budget; the paper's sizes are in its appendix, which we do not have). "
                   "(3) nuScenes data layout: the AgentFormer `nuscenes_pred` labels (2 Hz, 5 history steps) and "
                   "lane polylines traced from the 0.1 m raster maps instead of the devkit's vector map; and no "
                   "validation part, so the last epoch is evaluated. (4) The long-tail labels follow the paper's "
                   "three criteria with thresholds of our own (docs/long-tail.md): the subsets are comparable in "
                   "kind, not identical. (5) Table 6's paper column is nuScenes, ours ETH/UCY with a shorter "
                   "schedule than the main runs.")
        return "\n".join(out) + "\n"

    def build(self) -> str:
        cmds = []
        for d, script in ((self.eth_dir, "examples/reproduce.sh eth-ucy"), (self.nus_dir, "examples/reproduce.sh nuscenes")):
            sched = read_json(d / "schedule.json") if d else {}
            if sched:
                cmds.append(f"{script} {sched['raw']} {d} --epochs {sched['epochs']} --limit-train "
                            f"{sched['limit_train']} --seed {sched['seed']}" + (" --smoke" if sched.get("smoke") else ""))
        sched = read_json(self.abl_dir / "schedule.json") if self.abl_dir else {}
        if sched:
            raw = read_json(self.eth_dir / "schedule.json").get("raw", "<ETH/UCY raw>") if self.eth_dir else "<ETH/UCY raw>"
            cmds.append(f"examples/ablations.sh {raw} {self.abl_dir.parent.parent} --split {sched['split']} "
                        f"--epochs {sched['epochs']} --limit-train {sched['limit_train']} --seed {sched['seed']}"
                        + (" --smoke" if sched.get("smoke") else ""))
        commits = sorted({read_json(d / "schedule.json").get("commit", "unknown")
                          for d in (self.eth_dir, self.nus_dir, self.abl_dir) if d and (d / "schedule.json").is_file()})
        cmds.append(f".venv/bin/python examples/make_results.py --eth-ucy {self.eth_dir} --nuscenes {self.nus_dir} "
                    f"--out {self.out}")
        head = ("# Results on real data\n\n"
                "Generated by `examples/make_results.py`; do not edit by hand. Every figure in a column marked "
                "*(ours)* comes from the commands below (their report.json, metrics.csv, timings.tsv and "
                "benchmark output); the columns marked *(paper)* are the paper's own figures, transcribed in "
                "`examples/paper_tables.json`. Cells marked *not yet run* are parts of the schedule that had not "
                "finished when this file was generated. The results folders live outside the repository.\n\n"
                f"Machine: {platform.machine()} CPU, 2 cores shared with other jobs, Python "
                f"{platform.python_version()}; no GPU. Code: commit {', '.join(commits) or NOT_RUN} "
                "(the scripts ran on an exported snapshot of it, `git archive`).\n\n```bash\n" + "\n".join(cmds) + "\n```\n")
        return "\n".join([head, self.summary(), self.table5(), self.table1(), self.table2(), self.table3(),
                          self.table4(), self.table6(), self.table7(), self.learning_curve(), self.schedule(),
                          self.discussion()])


README_START, README_END = "<!-- results:start (examples/make_results.py) -->", "<!-- results:end -->"


def readme_block(b: Builder) -> str:
    """The README's short results section: the headline figures and the link to docs/results.md."""
    h = b.headline()
    lines = [README_START, "## Results on real data", "",
             "Measured on this repository's 2-core CPU with a short schedule (far shorter than the paper's GPU "
             "training); all tables, the schedule, the learning curve and what limits the figures are in "
             "[docs/results.md](docs/results.md). Reproduce with `examples/reproduce.sh eth-ucy|nuscenes RAW OUT` and "
             "`examples/ablations.sh RAW OUT`, then `python examples/make_results.py --readme README.md`.",
             ""]
    rows = []
    if h.get("eth_avg", {}).get("amd"):
        rows.append(["ETH/UCY average minADE20/minFDE20 (m)", pair(h["eth_avg"]["amd"]), ppair(b.paper["table5"]["avg"]),
                     pair(h["eth_avg"]["cv"])])
    if h.get("nus", {}).get("amd", {}).get("5"):
        n = h["nus"]
        rows.append(["nuScenes minADE5 / minFDE1 / MR5 at 6 s", f"{val(n['amd']['5'], 'minADE')} / "
                     f"{val(n['amd']['1'], 'minFDE')} / {val(n['amd']['5'], 'MR')}",
                     f"{b.paper['table4']['minADE_5']:.2f} / {b.paper['table4']['minFDE_1']:.2f} / "
                     f"{b.paper['table4']['MR_5']:.2f}",
                     f"{val(n['cv']['5'], 'minADE')} / {val(n['cv']['1'], 'minFDE')} / {val(n['cv']['5'], 'MR')}"])
    if rows:
        lines.append(table(["", "AMD (ours)", "AMD (paper)", "constant velocity (ours)"], rows))
    else:
        lines.append(f"Headline figures: {NOT_RUN}.\n")
    lines.append(README_END)
    return "\n".join(lines)


def update_readme(path: Path, block: str) -> None:
    """Replace the marked block of README.md (or append it once)."""
    text = path.read_text()
    if README_START in text and README_END in text:
        head, rest = text.split(README_START, 1)
        tail = rest.split(README_END, 1)[1]
        text = head + block + tail
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    path.write_text(text)


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--eth-ucy", default="/tmp/amd-results/eth-ucy", help="OUT of examples/reproduce.sh eth-ucy")
    ap.add_argument("--nuscenes", default="/tmp/amd-results/nuscenes", help="OUT of examples/reproduce.sh nuscenes")
    ap.add_argument("--ablations", default="", help="OUT/ablations/<split> of examples/ablations.sh "
                                                    "(default: under --eth-ucy)")
    ap.add_argument("--ablation-split", default="zara1")
    ap.add_argument("--paper", default=str(HERE / "paper_tables.json"))
    ap.add_argument("--out", default=str(HERE.parent / "docs" / "results.md"))
    ap.add_argument("--readme", default="", help="also update the results block of this README.md")
    args = ap.parse_args(argv)
    builder = Builder(args)
    text = builder.build()
    if args.readme:
        update_readme(Path(args.readme), readme_block(builder))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"results: {out}")
    return out


if __name__ == "__main__":
    main()
